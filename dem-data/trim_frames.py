#!/usr/bin/env python3
"""Keep only the last frame of a run's atoms.dump.gz and contacts.dump.gz (size budget).

Usage: python3 trim_frames.py RUN_DIR...

The frames are copied byte for byte (no reformatting); both dumps keep the same step, so the
atoms/contacts pairing and the cell.txt row of that step are unchanged.
"""
import gzip
import sys


def last_frame(path):
    """text of the last `ITEM: TIMESTEP` block of a gzip dump, and its step."""
    with gzip.open(path, "rt") as f:
        text = f.read()
    start = text.rfind("ITEM: TIMESTEP")
    if start < 0:
        raise SystemExit(f"{path}: no frame")
    block = text[start:]
    return block, int(block.split("\n", 2)[1])


def main():
    for run in sys.argv[1:]:
        blocks = {}
        for name in ("atoms.dump.gz", "contacts.dump.gz"):
            blocks[name] = last_frame(f"{run}/{name}")
        steps = {step for _, step in blocks.values()}
        if len(steps) != 1:
            raise SystemExit(f"{run}: last frames differ in step: {steps}")
        for name, (block, _) in blocks.items():
            with gzip.open(f"{run}/{name}", "wt", compresslevel=9) as f:
                f.write(block)
        print(f"{run}: kept step {steps.pop()}")


if __name__ == "__main__":
    main()
