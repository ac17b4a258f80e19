"""Night-town rendering throughput at 128x256: render + sensor model + writing, against the issue's 20 fps."""

from __future__ import annotations

import os
import platform
import tempfile
import time


def _frames_per_second(traverse: str, frames: int) -> float:
    import dataclasses
    from pathlib import Path

    from adfa.town import writer
    from adfa.town.profiles import PROFILES
    from adfa.town.scene import build_scene

    config = dataclasses.replace(PROFILES["demo"], size=(128, 256))
    scene = build_scene(config, 0, traverse)
    scene.timestamps = scene.timestamps[:frames]

    class Bar:
        def update(self, n):
            pass

    from adfa.town.renderer import Renderer

    renderer = Renderer(config.size, config.far, config.shadow_map)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        writer._write_traverse(Path(tmp), scene, renderer, False, Bar())
        elapsed = time.perf_counter() - start
    renderer.release()
    return frames / elapsed


def main() -> None:
    frames = 60
    day = _frames_per_second("day-train", frames)
    night = _frames_per_second("night-train", frames)
    print("## Night town rendering (benchmarks/bench_render.py)\n")
    print("Command: `.venv/bin/python -m benchmarks bench_render`  ")
    print(f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores (shared), Mesa llvmpipe via EGL  ")
    print("Peer: the issue's target of 20 frames per second (rendering, sensor model and writing together)\n")
    print("| traverse | frames | frames/s | vs 20 fps target |\n|---|---|---|---|")
    for name, fps in (("day-train", day), ("night-train", night)):
        print(f"| {name} | {frames} | {fps:.1f} | {fps / 20:.2f}x |")


if __name__ == "__main__":
    main()
