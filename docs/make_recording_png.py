"""Make docs/recording.png: a real 8 s multibody bump run, recorded and rendered headlessly.

    python docs/make_recording_png.py [--out docs/recording.png] [--keep DIR]

1. Runs ``scenarios/bump-c1.yaml`` on the multibody rig, passive (as
   ``savgs-rig run scenarios/bump-c1.yaml --set model=multibody
   --set controller.type=passive`` does) and writes its recording with
   :func:`savgs_rig.recording.write_recording`. Meshes come from ``meshes/``;
   any that are missing there are generated with :mod:`savgs_rig.meshes` into a
   temporary directory.
2. Opens it in a headless Rerun viewer (``rerun.experimental.ViewerClient``,
   which needs a Vulkan adapter: on Debian ``mesa-vulkan-drivers`` gives a
   software one), puts the time cursor on the bump (t = 3.27 s, the road's peak)
   and saves a screenshot.

See docs/README-recording.md.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BUMP_PEAK_S = 3.27  # the cam bump's peak: 6.5 periods of 1/1.984 Hz


def record(out_rrd: Path, mesh_tmp: Path) -> None:
    from savgs_rig import meshes, runner
    from savgs_rig.recording import write_recording
    from savgs_rig.scenario import load_scenario

    scenario = ROOT / "scenarios" / "bump-c1.yaml"
    scn, text, _ = load_scenario(scenario, ["model=multibody", "controller.type=passive"])
    t0 = time.perf_counter()
    setup, trace, _ = runner.execute(scn)
    summary = runner.summarise(setup, trace, scenario_path=str(scenario.relative_to(ROOT)),
                               total_wall_s=time.perf_counter() - t0)
    missing = [b for b in trace.bodies.values() if b.mesh and not (ROOT / b.mesh).is_file()]
    if missing:
        meshes.write_meshes(setup.cfg, mesh_tmp)
        for b in missing:
            b.mesh = str(mesh_tmp / Path(b.mesh).name)
    write_recording(out_rrd, trace, scenario_text=text, summary=summary)


def screenshot(rrd: Path, png: Path, port: int = 9877) -> None:
    from rerun.experimental import ViewerClient

    viewer = ViewerClient.spawn(headless=True, port=port, hide_welcome_screen=True)
    try:
        viewer.open(str(rrd.resolve()))
        viewer.set_time("sim_time", duration=np.timedelta64(int(BUMP_PEAK_S * 1e9), "ns"),
                        play_state="paused")
        time.sleep(2.0)  # let the software renderer settle on the new time
        viewer.save_screenshot(str(png.resolve()))
    finally:
        viewer.quit()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "recording.png"))
    ap.add_argument("--keep", help="directory to keep recording.rrd in")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rrd = Path(args.keep) / "recording.rrd" if args.keep else tmp / "recording.rrd"
        record(rrd, tmp / "meshes")
        print(f"recorded {rrd} ({os.path.getsize(rrd) / 1e6:.2f} MB)")
        screenshot(rrd, Path(args.out))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
