import contextlib

import pytest
import torch

from adfa.core import precision


@pytest.fixture(autouse=True)
def _fresh_detection(monkeypatch):
    monkeypatch.delenv("VPR_NIGHT_BF16", raising=False)
    precision.cpu_bf16_flags.cache_clear()


def _cpuinfo(tmp_path, flags):
    path = tmp_path / "cpuinfo"
    path.write_text(f"processor\t: 0\nflags\t\t: fpu sse2 avx2 {flags}\n\nprocessor\t: 1\nflags\t\t: fpu {flags}\n")
    return str(path)


def test_flags_read_from_cpuinfo(tmp_path):
    assert precision.cpu_bf16_flags(_cpuinfo(tmp_path, "avx512f amx_tile amx_bf16")) == ("amx_bf16",)
    assert precision.cpu_bf16_flags(_cpuinfo(tmp_path / "..", "avx512_bf16 amx_bf16")) == ("amx_bf16", "avx512_bf16")
    assert precision.cpu_bf16_flags(str(tmp_path / "missing")) == ()


@pytest.mark.parametrize("flags, expected", [("avx512f avx512_bf16", True), ("avx512f amx_tile", False)])
def test_cpu_autocast_follows_the_flags(monkeypatch, flags, expected):
    monkeypatch.setattr(precision, "cpu_bf16_flags", lambda: tuple(flags.split()) if "bf16" in flags else ())
    assert precision.bf16_supported("cpu") is expected
    assert isinstance(precision.autocast(True, "cpu"), torch.autocast) is expected
    assert not isinstance(precision.autocast(False, "cpu"), torch.autocast)


def test_environment_overrides_detection(monkeypatch):
    monkeypatch.setattr(precision, "cpu_bf16_flags", lambda: ("amx_bf16",))
    monkeypatch.setenv("VPR_NIGHT_BF16", "0")
    assert not precision.bf16_supported("cpu")
    monkeypatch.setattr(precision, "cpu_bf16_flags", lambda: ())
    monkeypatch.setenv("VPR_NIGHT_BF16", "1")
    assert precision.bf16_supported("cpu")


def test_cuda_always_supported():
    with pytest.warns(UserWarning) if not torch.cuda.is_available() else contextlib.nullcontext():
        assert isinstance(precision.autocast(True, "cuda"), torch.autocast)
    assert not isinstance(precision.autocast(False, "cuda"), torch.autocast)


def test_cpu_autocast_runs_convolutions_in_bf16(monkeypatch):
    monkeypatch.setenv("VPR_NIGHT_BF16", "1")
    conv = torch.nn.Conv2d(3, 4, 3)
    with precision.autocast(True, "cpu"):
        out = conv(torch.rand(1, 3, 8, 8))
    assert out.dtype == torch.bfloat16
