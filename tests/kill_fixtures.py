"""Writers killed mid-write in a real child process (imported by the fault tests; holds no tests).

`python_child` starts a Python snippet with the repository and tests/ importable. In the child,
`die_mid_write` wraps one file-writing function so that its n-th call (counting only files whose name holds
`match`) leaves the file it wrote at half its size and the process SIGKILLs itself: no cleanup, no `finally`,
as after a real kill. `run_killed` runs one `adfa` or `vpr-night` command line that way, `run_out_of_space`
one whose files may not grow past a size (as on a full disk); `output_files` gives what an output folder
holds, to compare a rerun with a clean run.
"""

import importlib
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def python_child(code: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{ROOT / 'tests'}", "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def hold_lock(output: Path, folder: bool = True, seconds: float = 60) -> subprocess.Popen:
    """A second process that holds the lock of `output` (`adfa.core.locks`) for `seconds`; kill it when done."""
    proc = python_child(f"""
        import time
        from adfa.core.locks import acquire
        acquire({str(output)!r}, folder={folder})
        print("held", flush=True)
        time.sleep({seconds})
    """)
    assert proc.stdout.readline().strip() == "held", proc.stderr.read()
    return proc


def die_mid_write(module: str, name: str, at: int, path_arg: int = 0, match: str = "") -> None:
    """Replace `module`'s `name` (dotted below the module: "DataFrame.to_csv"), a function that writes the file
    given as its `path_arg`-th positional argument: on the `at`-th call whose file name holds `match`, the file
    is cut to half its size and the process killed."""
    *owner_path, attribute = name.split(".")
    owner = importlib.import_module(module)
    for part in owner_path:
        owner = getattr(owner, part)
    real, calls = getattr(owner, attribute), [0]

    def dying(*args, **kwargs):
        result = real(*args, **kwargs)
        path = Path(args[path_arg])
        if match in path.name:
            calls[0] += 1
            if calls[0] == at:
                os.truncate(path, path.stat().st_size // 2)
                os.kill(os.getpid(), signal.SIGKILL)
        return result

    setattr(owner, attribute, dying)


def run_killed(prog: str, argv: list, writer: tuple[str, str], at: int, path_arg: int = 0, match: str = "") -> None:
    """Run `prog`'s (adfa or vpr_night) command line `argv` in a child whose `writer` (module, function) dies
    at its `at`-th write (`die_mid_write`); asserts that the child was killed there."""
    proc = python_child(f"""
        from kill_fixtures import die_mid_write
        die_mid_write({writer[0]!r}, {writer[1]!r}, {at}, {path_arg}, {match!r})
        from {prog}.cli import main
        main({[str(a) for a in argv]!r})
    """)
    out, err = proc.communicate()
    assert proc.returncode == -signal.SIGKILL, f"not killed at write {at} (exit {proc.returncode}): {err[-2000:]}"


def run_out_of_space(prog: str, argv: list, max_bytes: int) -> str:
    """Run `prog`'s command line `argv` in a child that may write no file past `max_bytes` (RLIMIT_FSIZE: the
    kernel refuses the write, with EFBIG where a full disk says ENOSPC); asserts that it exits 2 without a
    traceback and returns what it printed on stderr."""
    proc = python_child(f"""
        import resource, signal
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails instead of the process being killed
        resource.setrlimit(resource.RLIMIT_FSIZE, ({max_bytes}, {max_bytes}))
        from {prog}.cli import main
        raise SystemExit(main({[str(a) for a in argv]!r}))
    """)
    err = proc.communicate()[1]
    assert proc.returncode == 2 and "Traceback" not in err, err[-3000:]
    return err


def output_files(folder: Path) -> dict[str, bytes]:
    """{relative path: bytes} of every file under `folder` but its lock, the folder's own path in them (where
    a file records it) replaced by "<folder>"."""
    return {str(p.relative_to(folder)): p.read_bytes().replace(os.fsencode(folder), b"<folder>")
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != ".lock"}
