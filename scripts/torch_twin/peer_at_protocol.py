"""The PyTorch reference implementation that came with the project's original specification
(../shared/peers/pytorch_twin.py, outside the repository: docs/SPEC.md's network in torch, with
its own speed benchmark) at a protocol's lengths, for `jalmtp bench model --protocol av1|av2`
beside it (BENCHMARKS.md, "The Argoverse 2 protocol: cost"):

    python scripts/torch_twin/peer_at_protocol.py av2 [PEER_ARGS...]   # default: speed --threads 2

The peer's `Cfg` has Argoverse 1's 20 + 30 steps built in; this runs its `main` with `Tp` and
`Tf` replaced, nothing else changed. Needs torch."""

import sys
from pathlib import Path

LENGTHS = {"av1": (20, 30), "av2": (50, 60)}


def main():
    protocol = sys.argv[1] if len(sys.argv) > 1 else "av2"
    tp, tf = LENGTHS[protocol]
    peers = Path(__file__).resolve().parents[3] / "shared" / "peers"
    sys.path.insert(0, str(peers))
    import pytorch_twin as peer

    base = peer.Cfg
    peer.Cfg = lambda: base(Tp=tp, Tf=tf)
    sys.argv = ["pytorch_twin.py"] + (sys.argv[2:] or ["speed", "--threads", "2"])
    print(f"protocol {protocol}: Tp = {tp}, Tf = {tf}")
    peer.main()


if __name__ == "__main__":
    main()
