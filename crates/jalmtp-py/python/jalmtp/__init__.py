"""jalmtp from Python: Argoverse reading, the JAL-MTP model's input features, the traffic
simulator, the Argoverse metrics, trained-model forecasts and scene plots.

Everything runs in Rust (the ``jalmtp`` workspace's library crates) with the GIL released;
arrays come back as numpy arrays. Errors raise :class:`JalmtpError` with the Rust message,
which names the file, scenario or field at fault.

>>> import jalmtp
>>> ds = jalmtp.Dataset("data/av2-real-dev")
>>> batch = jalmtp.features(ds, indices=range(32))
>>> batch["lanes"].shape            # [B, N, H, 2], float32, agent frame
(32, 6, 50, 2)

For PyTorch, :class:`jalmtp.torch.FeatureDataset` wraps :func:`features` as a
``torch.utils.data.Dataset`` (torch is imported only when it is used).
"""

from ._jalmtp import (
    Dataset,
    Forecaster,
    JalmtpError,
    Scenario,
    default_feature_config,
    evaluate,
    features,
    load_scenario,
    metrics,
    plot_scene,
    proposals,
    simulate,
)

__all__ = [
    "Dataset",
    "Forecaster",
    "JalmtpError",
    "Scenario",
    "default_feature_config",
    "evaluate",
    "features",
    "load_scenario",
    "metrics",
    "plot_scene",
    "proposals",
    "simulate",
]
