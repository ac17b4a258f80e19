"""Night-town throughput at 128x256 (the demo profile): rendering, sensor model and writing together, as
`make_town` runs them, against a target of 20 frames per second on this 2-core machine.

The cores are shared with other work, so wall time alone says little: the process CPU time (all threads,
llvmpipe's included) is reported beside it, with the load average during the run. frames per CPU-second is
the rate one free core would give; the 2-core machine gives at most twice that.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time

TARGET_FPS = 20.0
FRAMES = 300
COMMAND = ".venv/bin/python -m benchmarks bench_render"


def _run(traverse: str, frames: int) -> dict:
    import dataclasses
    from pathlib import Path

    from adfa.town import writer
    from adfa.town.profiles import PROFILES
    from adfa.town.renderer import Renderer
    from adfa.town.scene import build_scene

    config = dataclasses.replace(PROFILES["demo"], size=(128, 256))
    scene = build_scene(config, 0, traverse)
    scene.timestamps = scene.timestamps[:frames]

    class Bar:
        def update(self, n):
            pass

    renderer = Renderer(config.size, config.far, config.shadow_map)
    with tempfile.TemporaryDirectory() as tmp:
        load0 = os.getloadavg()[0]
        wall, cpu = time.perf_counter(), time.process_time()
        writer._write_traverse(Path(tmp), scene, renderer, False, Bar())
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        load1 = os.getloadavg()[0]
    renderer.release()
    return {"frames": frames, "wall": wall, "cpu": cpu, "load": (load0 + load1) / 2}


def main() -> None:
    rows = [(name, _run(name, FRAMES)) for name in ("day-train", "night-train")]
    print("## Night town rendering (benchmarks/bench_render.py)\n")
    print(f"Command: `{COMMAND}`  ")
    print(f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores (shared), Mesa llvmpipe via EGL, 128x256, "
          f"{FRAMES} frames per traverse written as make_town writes them (PNG, depth .npy, semantic PNG)  ")
    print(f"Peer: the target of {TARGET_FPS:.0f} frames per second (rendering, sensor model and writing)\n")
    print("| traverse | load avg (1 min) | wall s | CPU s | frames/s (wall) | frames per CPU-second | "
          "wall vs target | CPU-second rate vs target |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in rows:
        fps, cps = r["frames"] / r["wall"], r["frames"] / r["cpu"]
        print(f"| {name} | {r['load']:.1f} | {r['wall']:.1f} | {r['cpu']:.1f} | {fps:.1f} | {cps:.1f} | "
              f"{fps / TARGET_FPS:.2f}x | {cps / TARGET_FPS:.2f}x |")
    print("\nframes per CPU-second = frames / process CPU time: what one free core sustains; with both cores free "
          "the wall rate can reach up to twice that (llvmpipe and the sensor/writer thread run in parallel).")


if __name__ == "__main__":
    main()
