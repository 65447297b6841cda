"""Bundle an in-between network: python -m model.gap_release RUN.npz OUT.npz --network-seconds LO HI

Copies a trained in-between model file (model/train_gap.py) with the gap lengths its correction
applies to, as the selection rule found them (docs/benchmarks/fill_gap.md): none of it for gaps
up to LO seconds, all of it from HI on. The weights are stored as float16 (as the bundled files).
"""
import argparse

from pvred_blender.core import inbetween


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("out")
    ap.add_argument("--network-seconds", type=float, nargs=2, required=True, metavar=("LO", "HI"))
    a = ap.parse_args(argv)
    gap = inbetween.load_gap_model(a.run)
    meta = dict(gap.meta, network_seconds=list(a.network_seconds), name=None)
    meta.pop("name")
    inbetween.save_gap_model(a.out, gap.weights, meta, dtype="float16")


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
