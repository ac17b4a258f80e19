"""benchmarks.profile_steps: the profile of a baseline trainer's step names its operators and a FLOP rate
as a share of the peak measured in the same run, and leaves torch's thread count as it found it."""

import re

import pytest
import torch

from benchmarks.profile_steps import main


@pytest.mark.parametrize("step", ["netvlad", "obj-c5"])
def test_profile_reports_convolutions_and_a_rate_against_the_peak(step, capsys):
    threads = torch.get_num_threads()
    main(["--threads", "1", "--steps", "1", "--top", "5", "--batch-size", "1", "--peak-side", "1024",
          "--steps-of", step])
    assert torch.get_num_threads() == threads
    out = capsys.readouterr().out
    assert f"### {step} (" in out and "aten::convolution_backward" in out
    work, seconds, rate, share = re.search(
        r"([\d.]+) GFLOP per step .*?, ([\d.]+) s per step while profiled: ([\d.]+) GFLOP/s, ([\d.]+)% of the peak",
        out).groups()
    assert float(work) > 0 and float(seconds) > 0
    peak = float(re.search(r"fp32 peak ([\d.]+) GFLOP/s at 1 threads", out).group(1))
    assert float(rate) == pytest.approx(float(work) / float(seconds), rel=0.05, abs=0.1)
    assert float(share) == pytest.approx(100 * float(rate) / peak, rel=0.05, abs=1)


def test_an_unknown_step_is_refused_with_the_list(capsys):
    with pytest.raises(SystemExit):
        main(["--steps-of", "known,nope"])
    assert "no step nope" in capsys.readouterr().err
