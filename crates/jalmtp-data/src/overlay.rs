//! The one JSON overlay of the workspace: a partial config (a `--config` file, a Python dict)
//! laid over a whole one, object by object, so every section of every config merges field by
//! field (the run config, the simulator's config, the Python module's feature and simulator
//! configs).

use serde_json::Value;

/// `over` merged into `base`: objects key by key, recursively; anything else (numbers,
/// strings, arrays, `null`) replaces what `base` holds. Keys `base` lacks are added, so the
/// type deserialised from the result names an unknown key where it refuses them.
pub fn overlay(base: &mut Value, over: &Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) => overlay(slot, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (slot, v) => *slot = v.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_objects_merge_and_values_replace() {
        let mut base = serde_json::json!({"a": 1, "b": {"c": 2, "d": [1, 2]}, "e": {"f": 3}});
        overlay(
            &mut base,
            &serde_json::json!({"b": {"d": [5]}, "e": null, "g": true}),
        );
        assert_eq!(
            base,
            serde_json::json!({"a": 1, "b": {"c": 2, "d": [5]}, "e": null, "g": true})
        );
    }
}
