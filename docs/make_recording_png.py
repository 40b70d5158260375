"""Make docs/recording.png: a real multibody bump run, recorded and rendered headlessly.

    python docs/make_recording_png.py [--out docs/recording.png] [--keep DIR]
                                      [--set KEY=VALUE ...] [--time S]

1. ``savgs-rig run scenarios/bump-c1.yaml --set model=multibody
   --set controller.type=passive --out DIR`` (the overrides are the defaults
   of ``--set``), which writes ``DIR/recording.rrd``.
2. Opens it in a headless Rerun viewer (``rerun.experimental.ViewerClient``; it
   needs a Vulkan adapter: on Debian ``mesa-vulkan-drivers`` gives a software
   one, no X display needed), puts the time cursor on the bump (t = 3.27 s, the
   road's peak) and saves a screenshot of the whole viewer (1920 x 1080).

See docs/README-recording.md.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BUMP_PEAK_S = 3.27  # the cam bump's peak: 6.5 periods of 1/1.984 Hz
DEFAULT_SET = ["model=multibody", "controller.type=passive"]


def screenshot(rrd: Path, png: Path, at_s: float = BUMP_PEAK_S, port: int = 9877) -> None:
    """Render a recording in a headless viewer with the time cursor at ``at_s`` [s]."""
    from rerun.experimental import ViewerClient

    viewer = ViewerClient.spawn(headless=True, port=port, hide_welcome_screen=True)
    try:
        viewer.open(str(rrd.resolve()))
        viewer.set_time("sim_time", duration=np.timedelta64(int(round(at_s * 1e9)), "ns"),
                        play_state="paused")
        time.sleep(2.0)  # let the software renderer draw the new time
        viewer.save_screenshot(str(png.resolve()))
    finally:
        viewer.quit()


def main() -> None:
    from savgs_rig.cli import main as cli

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "recording.png"))
    ap.add_argument("--keep", help="directory for the run's output (default: a temporary one)")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "bump-c1.yaml"))
    ap.add_argument("--set", dest="overrides", action="append", default=None)
    ap.add_argument("--time", type=float, default=BUMP_PEAK_S, help="time cursor [s]")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.keep) if args.keep else Path(tmp)
        cmd = ["run", args.scenario, "--out", str(out)]
        for o in args.overrides or DEFAULT_SET:
            cmd += ["--set", o]
        if cli(cmd) != 0:
            raise SystemExit("the run failed; no picture made")
        screenshot(out / "recording.rrd", Path(args.out), args.time)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
