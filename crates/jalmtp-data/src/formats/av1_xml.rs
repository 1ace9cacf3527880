//! Argoverse 1 city vector map XML (`pruned_argoverse_*_vector_map.xml`), read with quick-xml;
//! also written, since the real city maps cannot be shipped.
//!
//! Layout (argoverse-api `data_loading/vector_map_loader.py`): a root element
//! (`<ArgoverseVectorMap>`) whose children are `<node id x y [height]>` and
//! `<way lane_id=..>`. A way holds `<nd ref=..>` (its centerline, in driving order) and
//! `<tag k=.. v=..>`: `has_traffic_control` and `is_intersection` (`True`/`False`),
//! `turn_direction` (`NONE`/`LEFT`/`RIGHT`), `l_neighbor_id` and `r_neighbor_id` (an id or
//! `None`), and any number of `predecessor` / `successor` tags, one id each.
//!
//! Decisions, each tested:
//! - The five single-valued tags are required (the official loader fails without them); a
//!   repeated one is an error; tags with other keys are ignored (the official loader stores and
//!   never reads them). Children other than `node`/`way` (root) or `nd`/`tag` (way) are errors,
//!   as in the official loader.
//! - `nd` refs are resolved after the whole file is read, so nodes may follow the ways that use
//!   them (the official loader needs them first; our writer always puts them first). A ref to a
//!   missing node, a duplicate node id, a non-numeric or non-finite coordinate, a way without
//!   `lane_id` and a way with fewer than 2 `nd`s are errors naming the way or node.
//! - `height` is read and checked but not kept ([`crate::map::LaneSegment::centerline`] is
//!   planar), so it is not written either.
//! - AV1 lanes get [`LaneType::Vehicle`], no boundaries and mark types `UNKNOWN` on both sides
//!   (AV1 records no paint; AV2's `NONE` would claim there is none).
//! - The writer emits every lane's centerline vertices as nodes numbered 0, 1, ... in lane-id
//!   order, then the ways, with coordinates in shortest round-trip form, so a written map reads
//!   back equal. Lanes without AV1 attributes (AV2 lanes) are written with `turn_direction`
//!   `NONE` and `has_traffic_control` `False`.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use quick_xml::events::{BytesDecl, BytesStart, Event};
use quick_xml::{Reader, Writer, XmlVersion};

use crate::error::{DataError, Result};
use crate::map::{LaneId, LaneSegment, LaneType, TurnDirection, VectorMap};

/// Mark type given to both sides of every AV1 lane.
pub const AV1_MARK_TYPE: &str = "UNKNOWN";

/// Root element name of the official files.
const ROOT: &str = "ArgoverseVectorMap";

fn malformed(path: &Path, message: impl Into<String>) -> DataError {
    DataError::Malformed {
        path: path.to_path_buf(),
        format: "XML",
        message: message.into(),
    }
}

/// Value of attribute `name` of `e`, unescaped.
fn attr(path: &Path, e: &BytesStart, name: &str) -> Result<Option<String>> {
    let a = e
        .try_get_attribute(name)
        .map_err(|err| malformed(path, format!("<{}>: {err}", e.name().as_ref())))?;
    match a {
        None => Ok(None),
        Some(a) => a
            .normalized_value(XmlVersion::Implicit1_0)
            .map(|v| Some(v.into_owned()))
            .map_err(|err| malformed(path, format!("<{}>: {err}", e.name().as_ref()))),
    }
}

fn parse_f64(path: &Path, what: &str, field: &str, v: &str) -> Result<f64> {
    match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(x) => Err(DataError::invalid_field(
            path,
            field,
            format!("{what}: non-finite value {x}"),
        )),
        Err(_) => Err(DataError::invalid_field(
            path,
            field,
            format!("{what}: `{v}` is not a number"),
        )),
    }
}

fn parse_id(path: &Path, what: &str, field: &str, v: &str) -> Result<u64> {
    v.trim()
        .parse::<u64>()
        .map_err(|_| DataError::invalid_field(path, field, format!("{what}: `{v}` is not an id")))
}

fn parse_bool(path: &Path, what: &str, field: &str, v: &str) -> Result<bool> {
    match v {
        "True" => Ok(true),
        "False" => Ok(false),
        _ => Err(DataError::invalid_field(
            path,
            field,
            format!("{what}: `{v}` is neither True nor False"),
        )),
    }
}

/// Node coordinates by id, kept until every way's refs can be resolved.
type Nodes = HashMap<u64, [f64; 2]>;

/// A way as read, before its node refs are resolved.
#[derive(Default)]
struct RawWay {
    lane_id: LaneId,
    refs: Vec<u64>,
    tags: HashMap<String, String>,
    predecessors: Vec<LaneId>,
    successors: Vec<LaneId>,
}

const SINGLE_TAGS: [&str; 5] = [
    "has_traffic_control",
    "turn_direction",
    "is_intersection",
    "l_neighbor_id",
    "r_neighbor_id",
];

impl RawWay {
    /// The prefix of every error about this way, so all of them name it alike.
    fn what(&self) -> String {
        format!("way {}", self.lane_id)
    }

    /// Appends the node ref of an `<nd ref=..>` child.
    fn read_nd(&mut self, path: &Path, e: &BytesStart) -> Result<()> {
        let what = self.what();
        let v = attr(path, e, "ref")?.ok_or_else(|| DataError::MissingField {
            path: path.to_path_buf(),
            field: format!("{what}: nd.ref"),
        })?;
        self.refs.push(parse_id(path, &what, "nd.ref", &v)?);
        Ok(())
    }

    /// Records a `<tag k=.. v=..>` child: topology tags accumulate, single-valued ones may
    /// appear once, others are ignored.
    fn read_tag(&mut self, path: &Path, e: &BytesStart) -> Result<()> {
        let what = self.what();
        let (Some(k), Some(v)) = (attr(path, e, "k")?, attr(path, e, "v")?) else {
            return Err(DataError::MissingField {
                path: path.to_path_buf(),
                field: format!("{what}: tag k/v"),
            });
        };
        match k.as_str() {
            "predecessor" => self.predecessors.push(parse_id(path, &what, &k, &v)?),
            "successor" => self.successors.push(parse_id(path, &what, &k, &v)?),
            _ if SINGLE_TAGS.contains(&k.as_str()) && self.tags.insert(k.clone(), v).is_some() => {
                return Err(DataError::invalid_field(
                    path,
                    k,
                    format!("{what}: tag given twice"),
                ));
            }
            // First sight of a single-valued tag (stored by the guard), or an unknown key,
            // ignored like the official loader does.
            _ => {}
        }
        Ok(())
    }
}

/// State of the streaming pass: what has been read so far and where in the tree it is.
struct XmlPass<'p> {
    path: &'p Path,
    nodes: Nodes,
    ways: Vec<RawWay>,
    /// Element stack below the root: 0 = outside the root, 1 = in the root, 2 = in a child.
    depth: usize,
    seen_root: bool,
    /// The `<way>` whose children are being read.
    current: Option<RawWay>,
}

impl<'p> XmlPass<'p> {
    fn new(path: &'p Path) -> Self {
        Self {
            path,
            nodes: HashMap::new(),
            ways: Vec::new(),
            depth: 0,
            seen_root: false,
            current: None,
        }
    }

    /// Handles a start (`is_start`) or empty element; `pos` is the reader's byte position.
    fn element(&mut self, e: &BytesStart, is_start: bool, pos: u64) -> Result<()> {
        if self.depth == 0 {
            if self.seen_root {
                return Err(malformed(self.path, "more than one root element"));
            }
            self.seen_root = true;
            if is_start {
                self.depth = 1;
            }
            return Ok(());
        }
        let name = e.name().as_ref().to_string();
        let path = self.path;
        let unexpected = || malformed(path, format!("unexpected element <{name}> at byte {pos}"));
        match (self.depth, name.as_str()) {
            (1, "node") => self.read_node(e)?,
            (1, "way") => self.read_way(e, is_start)?,
            (2, child) => match (&mut self.current, child) {
                // Children of a <node> (none in the official files) are ignored.
                (None, _) => {}
                (Some(w), "nd") => w.read_nd(path, e)?,
                (Some(w), "tag") => w.read_tag(path, e)?,
                (Some(_), _) => return Err(unexpected()),
            },
            _ => return Err(unexpected()),
        }
        if is_start {
            self.depth += 1;
        }
        Ok(())
    }

    /// Handles an end tag: a way is filed only when closed, once all its children are read.
    fn end(&mut self) {
        self.depth = self.depth.saturating_sub(1);
        if self.depth == 1
            && let Some(w) = self.current.take()
        {
            self.ways.push(w);
        }
    }

    /// Reads a `<node id x y [height]>`; `height` is only checked, as centerlines are planar.
    fn read_node(&mut self, e: &BytesStart) -> Result<()> {
        let path = self.path;
        let id_s = attr(path, e, "id")?.ok_or_else(|| DataError::MissingField {
            path: path.to_path_buf(),
            field: "node.id".into(),
        })?;
        let id = parse_id(path, "node", "node.id", &id_s)?;
        let what = format!("node {id}");
        let mut xy = [0.0; 2];
        for (k, c) in ["x", "y"].iter().enumerate() {
            let v = attr(path, e, c)?.ok_or_else(|| DataError::MissingField {
                path: path.to_path_buf(),
                field: format!("node {id}: {c}"),
            })?;
            xy[k] = parse_f64(path, &what, c, &v)?;
        }
        if let Some(h) = attr(path, e, "height")? {
            parse_f64(path, &what, "height", &h)?;
        }
        if self.nodes.insert(id, xy).is_some() {
            return Err(DataError::invalid_field(
                path,
                "node.id",
                format!("node {id} appears twice"),
            ));
        }
        Ok(())
    }

    /// Reads a `<way lane_id=..>`; an empty `<way/>` gets no end tag, so it is filed at once.
    fn read_way(&mut self, e: &BytesStart, is_start: bool) -> Result<()> {
        let path = self.path;
        let v = attr(path, e, "lane_id")?.ok_or_else(|| DataError::MissingField {
            path: path.to_path_buf(),
            field: format!("way.lane_id (way #{})", self.ways.len() + 1),
        })?;
        let lane_id = parse_id(path, "way", "way.lane_id", &v)?;
        let w = RawWay {
            lane_id,
            ..Default::default()
        };
        if is_start {
            self.current = Some(w);
        } else {
            self.ways.push(w);
        }
        Ok(())
    }

    /// Checks the document was complete and hands over the nodes and raw ways.
    fn finish(self) -> Result<(Nodes, Vec<RawWay>)> {
        if self.depth > 0 {
            return Err(malformed(
                self.path,
                "unexpected end of file: the file is truncated (elements left open)",
            ));
        }
        if !self.seen_root {
            return Err(malformed(self.path, "no root element"));
        }
        Ok((self.nodes, self.ways))
    }
}

/// Reads `text` in one streaming pass into its nodes and (unresolved) ways.
fn scan(path: &Path, text: &str) -> Result<(Nodes, Vec<RawWay>)> {
    let mut reader = Reader::from_str(text);
    let mut pass = XmlPass::new(path);
    loop {
        let ev = reader
            .read_event()
            .map_err(|e| malformed(path, format!("at byte {}: {e}", reader.error_position())))?;
        let pos = reader.buffer_position();
        match ev {
            Event::Eof => break,
            Event::Start(e) => pass.element(&e, true, pos)?,
            Event::Empty(e) => pass.element(&e, false, pos)?,
            Event::End(_) => pass.end(),
            // The official files have no text content: text that is not whitespace is a tag
            // whose `<` was lost (a `<nd ref=.../>` turned into text would silently drop a
            // node of its lane).
            Event::Text(t) => {
                let raw = t.into_inner();
                if !raw.trim().is_empty() {
                    let shown: String = raw.chars().take(40).collect();
                    return Err(malformed(
                        path,
                        format!("unexpected text `{}` at byte {pos}", shown.trim()),
                    ));
                }
            }
            Event::CData(_) => {
                return Err(malformed(path, format!("unexpected CDATA at byte {pos}")));
            }
            // Declarations, comments, whitespace: nothing to read.
            _ => {}
        }
    }
    pass.finish()
}

/// Turns a raw way into a lane: its refs become the centerline, its tags the AV1 attributes.
fn resolve_way(path: &Path, nodes: &Nodes, w: RawWay) -> Result<LaneSegment> {
    let what = w.what();
    let tag = |k: &str| -> Result<&str> {
        w.tags
            .get(k)
            .map(String::as_str)
            .ok_or_else(|| DataError::MissingField {
                path: path.to_path_buf(),
                field: format!("{what}: tag {k}"),
            })
    };
    let turn = match tag("turn_direction")? {
        "NONE" => TurnDirection::None,
        "LEFT" => TurnDirection::Left,
        "RIGHT" => TurnDirection::Right,
        other => {
            return Err(DataError::invalid_field(
                path,
                "turn_direction",
                format!("{what}: unknown turn direction `{other}` (NONE, LEFT or RIGHT)"),
            ));
        }
    };
    let neighbor = |k: &str| -> Result<Option<LaneId>> {
        match tag(k)? {
            "None" => Ok(None),
            v => parse_id(path, &what, k, v).map(Some),
        }
    };
    let mut centerline = Vec::with_capacity(w.refs.len());
    for r in &w.refs {
        let p = nodes.get(r).ok_or_else(|| {
            DataError::invalid_field(path, "nd.ref", format!("{what}: node {r} does not exist"))
        })?;
        centerline.push(*p);
    }
    Ok(LaneSegment {
        id: w.lane_id,
        is_intersection: parse_bool(path, &what, "is_intersection", tag("is_intersection")?)?,
        lane_type: LaneType::Vehicle,
        centerline,
        left_boundary: Vec::new(),
        right_boundary: Vec::new(),
        left_mark_type: AV1_MARK_TYPE.into(),
        right_mark_type: AV1_MARK_TYPE.into(),
        successors: w.successors,
        predecessors: w.predecessors,
        left_neighbor: neighbor("l_neighbor_id")?,
        right_neighbor: neighbor("r_neighbor_id")?,
        turn_direction: Some(turn),
        has_traffic_control: Some(parse_bool(
            path,
            &what,
            "has_traffic_control",
            tag("has_traffic_control")?,
        )?),
    })
}

/// Reads an AV1 vector-map XML. The map's name is the file stem.
pub fn read_vector_map_xml(path: &Path) -> Result<VectorMap> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
    let (nodes, ways) = scan(path, &text)?;
    let lanes = ways
        .into_iter()
        .map(|w| resolve_way(path, &nodes, w))
        .collect::<Result<Vec<_>>>()?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    VectorMap::new(
        name,
        lanes,
        Vec::new(),
        Vec::new(),
        &path.display().to_string(),
    )
}

fn turn_str(t: Option<TurnDirection>) -> &'static str {
    match t {
        None | Some(TurnDirection::None) => "NONE",
        Some(TurnDirection::Left) => "LEFT",
        Some(TurnDirection::Right) => "RIGHT",
    }
}

fn bool_str(b: bool) -> &'static str {
    if b { "True" } else { "False" }
}

/// Writes `map`'s centerlines and topology as an AV1 vector-map XML: all nodes first, then the
/// ways, lanes in id order. Errors, before writing anything, on a non-finite coordinate or a
/// centerline of fewer than 2 points.
pub fn write_vector_map_xml(map: &VectorMap, path: &Path) -> Result<()> {
    let ctx = path.display().to_string();
    let mut lanes: Vec<&LaneSegment> = map.lanes.iter().collect();
    lanes.sort_by_key(|l| l.id);
    for l in &lanes {
        if l.centerline.len() < 2 {
            return Err(DataError::invalid(
                &ctx,
                format!(
                    "lane {}: centerline has {} point(s)",
                    l.id,
                    l.centerline.len()
                ),
            ));
        }
        if !l.centerline.iter().flatten().all(|v| v.is_finite()) {
            return Err(DataError::invalid(
                &ctx,
                format!("lane {}: non-finite coordinate", l.id),
            ));
        }
    }
    let io = |e: std::io::Error| DataError::io(path, e);
    let file = crate::atomic::AtomicFile::create(path).map_err(io)?;
    let mut w = Writer::new_with_indent(std::io::BufWriter::new(file), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("utf-8"), None)))
        .map_err(io)?;
    w.create_element(ROOT)
        .write_inner_content(|w| {
            let mut next = 0u64;
            for l in &lanes {
                for p in &l.centerline {
                    w.create_element("node")
                        .with_attribute(("id", next.to_string().as_str()))
                        .with_attribute(("x", p[0].to_string().as_str()))
                        .with_attribute(("y", p[1].to_string().as_str()))
                        .write_empty()?;
                    next += 1;
                }
            }
            let mut next = 0u64;
            for l in &lanes {
                let id = l.id.to_string();
                w.create_element("way")
                    .with_attribute(("lane_id", id.as_str()))
                    .write_inner_content(|w| {
                        let nb =
                            |n: Option<LaneId>| n.map_or("None".to_string(), |v| v.to_string());
                        let tags = [
                            (
                                "has_traffic_control",
                                bool_str(l.has_traffic_control.unwrap_or(false)).to_string(),
                            ),
                            ("turn_direction", turn_str(l.turn_direction).to_string()),
                            ("is_intersection", bool_str(l.is_intersection).to_string()),
                            ("l_neighbor_id", nb(l.left_neighbor)),
                            ("r_neighbor_id", nb(l.right_neighbor)),
                        ];
                        for (k, v) in &tags {
                            w.create_element("tag")
                                .with_attribute(("k", *k))
                                .with_attribute(("v", v.as_str()))
                                .write_empty()?;
                        }
                        for _ in &l.centerline {
                            w.create_element("nd")
                                .with_attribute(("ref", next.to_string().as_str()))
                                .write_empty()?;
                            next += 1;
                        }
                        for (k, ids) in [
                            ("predecessor", &l.predecessors),
                            ("successor", &l.successors),
                        ] {
                            for v in ids {
                                w.create_element("tag")
                                    .with_attribute(("k", k))
                                    .with_attribute(("v", v.to_string().as_str()))
                                    .write_empty()?;
                            }
                        }
                        Ok(())
                    })?;
            }
            Ok(())
        })
        .map_err(io)?;
    let mut inner = w.into_inner();
    inner.write_all(b"\n").map_err(io)?;
    inner
        .into_inner()
        .map_err(|e| io(e.into_error()))?
        .commit()
        .map_err(io)
}
