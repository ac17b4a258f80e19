"""`adfa train-day`: config checks, sample order, exact resume after SIGKILL, two torchrun processes, predictor."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from test_train_day_synthetic import WallTriplets

from adfa.core.errors import UserError
from adfa.core.fileio import load_checkpoint, write_json
from adfa.core.runs import RunDir
from adfa.inference.predictor import load_predictor
from adfa.nets.resnet import ResNetEncoder
from adfa.train_day.config import PROFILES, TrainDayConfig
from adfa.train_day.loop import train_day
from adfa.train_day.sample_order import StepBatches
from adfa.training.distributed import setup

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tests" / "test_train_day_synthetic.py"
TINY = dataclasses.replace(PROFILES["tiny"], steps=3, checkpoint_every=1)


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory, one_thread):
    """Three unbroken tiny steps on the synthetic wall."""
    out = tmp_path_factory.mktemp("ref") / "run"
    result = train_day(RunDir(out), TINY, WallTriplets(), setup("cpu"), profile="tiny")
    return out, result


def _script(*args, **kw):
    return subprocess.Popen([sys.executable, str(SCRIPT), *map(str, args)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_freed_step_memory_is_reused_without_page_faults():
    """After keep_freed_memory (the trainers call it), buffers freed by one step come back to the next without
    fresh pages (glibc's defaults fault them in anew for the first few steps: ~16,000 faults for 64 MB). Measured in
    a fresh interpreter: malloc's thresholds are process state, and earlier tests' allocations shift them."""
    code = """
import resource, sys, torch
from adfa.training.memory import keep_freed_memory
if sys.argv[1] == "keep" and not keep_freed_memory():
    sys.exit(3)
def faults_of_one_step():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    buffers = [torch.empty(1 << 20).fill_(1.0) for _ in range(16)]  # 16 x 4 MB held together, then freed
    del buffers
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
print(*[faults_of_one_step() for _ in range(5)])
"""
    faults = {}
    for mode in ("keep", "default"):
        out = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True)
        if out.returncode == 3:
            pytest.skip("not glibc: malloc's thresholds cannot be set")
        assert out.returncode == 0, out.stderr
        faults[mode] = [int(n) for n in out.stdout.split()]
    # the fifth step kept its pages; glibc's defaults fault the freed buffers in anew on the next step (~16,000),
    # and on later ones or not as the heap's layout happens to allow a trim (0 or ~16,000: not a control)
    assert faults["keep"][-1] < 1000 < faults["default"][1]


def test_config_checks():
    assert PROFILES["paper"].height == 256 and PROFILES["paper"].width == 512 and PROFILES["paper"].epochs == 40
    # the paper profile keeps Monodepth2's optimiser and pose head; only the demo profile departs from them
    assert PROFILES["paper"].learning_rate == 1e-4 and PROFILES["paper"].pose_translation_scale == 0.01
    with pytest.raises(UserError, match="multiples of 32"):
        TrainDayConfig(height=100).validate()
    with pytest.raises(UserError, match="encoder_layers 20"):
        TrainDayConfig(encoder_layers=20).validate()
    with pytest.raises(UserError, match="disparity 'linear'"):
        TrainDayConfig(disparity="linear").validate()
    with pytest.raises(UserError, match="learning_rate 0.0, pose_translation_scale 0.01 and pose_unit_m 20.0 must"):
        TrainDayConfig(learning_rate=0.0).validate()
    with pytest.raises(UserError, match="pose_unit_m -1.0 must be positive"):
        TrainDayConfig(poses="vo", pose_unit_m=-1.0).validate()
    with pytest.raises(UserError, match="poses 'gps': choose one of posenet, vo, ins"):
        TrainDayConfig(poses="gps").validate()
    assert PROFILES["paper"].poses == "posenet" and PROFILES["paper"].depth_unit_m == 1.0
    assert PROFILES["demo"].known_poses and PROFILES["demo"].depth_unit_m == PROFILES["demo"].pose_unit_m
    with pytest.raises(UserError, match="smoothness_weight -0.1 at least 0"):
        TrainDayConfig(smoothness_weight=-0.1).validate()


def test_step_batches_shard_and_resume():
    full = list(StepBatches(10, 4, seed=3, start=0, total=6))
    assert all(len(b) == 4 and len(set(b)) == 4 for b in full)
    assert sorted(full[0] + full[1]) != list(range(8)) or full[0] != full[2]  # epochs are reshuffled
    assert full[0] + full[1] != full[2] + full[3]
    assert list(StepBatches(10, 4, seed=3, start=4, total=6)) == full[4:]
    ranks = [list(StepBatches(10, 4, seed=3, start=0, total=6, rank=r, world_size=2)) for r in (0, 1)]
    assert [a + b for a, b in zip(*ranks, strict=True)] == full
    with pytest.raises(UserError, match="does not split over 3"):
        StepBatches(10, 4, 0, 0, 1, world_size=3)
    with pytest.raises(UserError, match="fewer than one batch"):
        StepBatches(3, 4, 0, 0, 1)


def test_run_folder_and_log(reference_run):
    out, result = reference_run
    run = RunDir(out)
    info = run.info()
    assert info["kind"] == "day-depth" and info["config"]["steps"] == 3 and info["seed"] == 0
    records = run.read_log()
    assert [r["step"] for r in records] == [1, 2, 3]
    assert all(0 < r["loss"] < 1 and 0 <= r["automask_kept"] <= 1 for r in records)
    assert records[-1]["photometric"] < records[0]["photometric"]  # it learns the wall
    assert [r["lr"] for r in records] == [1e-4, 1e-4, 5e-5]  # halved from step 3/5 * 3 = 1.8 (0-based) on
    assert (out / "loss.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in run.checkpoint_dir.iterdir()) == ["step-00000002.pt", "step-00000003.pt"]
    state, meta = load_checkpoint(run.latest_checkpoint(), "day-depth")
    assert meta["step"] == 3 and meta["world_size"] == 1
    assert set(state) >= {"day_encoder", "depth_decoder", "pose_encoder", "pose_decoder", "optimizer", "scheduler"}
    with pytest.raises(UserError, match="already holds a run"):
        train_day(run, TINY, WallTriplets(), setup("cpu"))
    with pytest.raises(UserError, match="8 training samples, fewer than one batch of 16"):
        train_day(RunDir(out.parent / "small"), dataclasses.replace(TINY, batch_size=16), WallTriplets(), setup("cpu"))
    assert not (out.parent / "small").exists()
    with pytest.raises(UserError, match="changed: batch_size"):
        train_day(run, dataclasses.replace(TINY, batch_size=4), WallTriplets(), setup("cpu"), resume=True)


def test_sigkill_loses_only_steps_since_the_checkpoint_and_resume_is_exact(tmp_path, reference_run):
    out = tmp_path / "run"
    proc = _script("--out", out, "--delay", 0.5)
    ckpt_dir = out / "checkpoints"
    deadline = time.time() + 60
    while not list(ckpt_dir.glob("step-*.pt")) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    run = RunDir(out)
    assert run.latest_checkpoint().name == "step-00000001.pt"  # killed during step 2
    result = train_day(run, TINY, WallTriplets(), setup("cpu"), profile="tiny", resume=True)
    assert result.step == 3 and [r["step"] for r in run.read_log()] == [1, 2, 3]
    reference = reference_run[1].model.state_dict()
    for name, tensor in result.model.state_dict().items():
        assert torch.equal(tensor, reference[name]), name



@pytest.mark.parametrize("kill_at", [2, 3])
def test_sigkill_mid_checkpoint_write_then_resume_equals_an_unbroken_run(tmp_path, reference_run, kill_at):
    """SIGKILL half-way through writing the checkpoint of step kill_at (3: the last): the half-written file
    is never taken for a checkpoint, and resuming ends with the unbroken run's weights."""
    out = tmp_path / "run"
    code = f"""
import io, os, signal, sys
import torch
sys.path[:0] = [{str(ROOT)!r}, {str(ROOT / "tests")!r}]
from test_train_day_synthetic import main
saves, real = [0], torch.save

def dying(obj, path, *args, **kwargs):
    saves[0] += 1
    if saves[0] == {kill_at}:
        buffer = io.BytesIO()
        real(obj, buffer)
        open(path, "wb").write(buffer.getvalue()[:len(buffer.getvalue()) // 2])
        os.kill(os.getpid(), signal.SIGKILL)
    real(obj, path, *args, **kwargs)

torch.save = dying
main(["--out", {str(out)!r}])
"""
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.wait() == -signal.SIGKILL, proc.stderr.read()
    run = RunDir(out)
    assert run.latest_checkpoint().name == f"step-{kill_at - 1:08d}.pt"
    result = train_day(run, TINY, WallTriplets(), setup("cpu"), profile="tiny", resume=True)
    assert result.step == 3 and [r["step"] for r in run.read_log()] == [1, 2, 3]
    assert sorted(p.name for p in run.checkpoint_dir.iterdir()) == ["step-00000002.pt", "step-00000003.pt"]
    reference = reference_run[1].model.state_dict()
    for name, tensor in result.model.state_dict().items():
        assert torch.equal(tensor, reference[name]), name

class _CtrlCAt(WallTriplets):
    """Sends this process SIGINT (Ctrl-C) while loading sample number `at`."""

    def __init__(self, at):
        super().__init__()
        self.at, self.loaded = at, 0

    def __getitem__(self, i):
        self.loaded += 1
        if self.loaded == self.at:
            os.kill(os.getpid(), signal.SIGINT)
        return super().__getitem__(i)


def test_ctrl_c_checkpoints_the_last_whole_step(tmp_path, one_thread):
    run = RunDir(tmp_path / "run")
    config = dataclasses.replace(TINY, steps=40, checkpoint_every=100)
    # Python's own handler, whatever this process inherited (a background job starts with SIGINT ignored)
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            train_day(run, config, _CtrlCAt(at=3), setup("cpu"))  # during the first sample of step 2
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the trainer's handler is gone
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert [r["step"] for r in run.read_log()] == [1, 2]  # step 2 is finished, then the run stops
    assert run.latest_checkpoint().name == "step-00000002.pt"


def test_torchrun_two_cpu_processes_stay_in_sync(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2", str(SCRIPT),
           "--out", str(out), "--steps", "1", "--checksum", str(tmp_path / "sums")]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=240,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    sums = [json.loads((tmp_path / f"sums.{r}").read_text()) for r in (0, 1)]
    assert sums[0] == sums[1]  # DDP averaged the gradients: both ranks hold the same weights
    _, meta = load_checkpoint(RunDir(out).latest_checkpoint(), "day-depth")
    state, _ = load_checkpoint(RunDir(out).latest_checkpoint(), "day-depth")
    assert meta["world_size"] == 2 and not torch.equal(state["rng"][0]["torch"], state["rng"][1]["torch"])
    assert [r["step"] for r in RunDir(out).read_log()] == [1]


def test_load_predictor_predicts_metres_and_rejects_mismatches(tmp_path, reference_run):
    out, result = reference_run
    predictor = load_predictor(out)
    assert predictor.input_size == (64, 64)
    images = WallTriplets(size=(64, 64))[0]["color"][:2]
    depth = predictor.predict_depth(images)
    assert depth.shape == (2, 1, 64, 64) and (depth >= 0.1).all() and (depth <= 100).all()
    model = result.model.eval()
    with torch.no_grad():
        want = 1 / (0.01 + 9.99 * model.depth_decoder(model.day_encoder(images))[0])
    torch.testing.assert_close(depth, want)
    assert predictor.predict_depth(torch.rand(1, 3, 48, 80)).shape == (1, 1, 48, 80)

    info = json.loads((out / "run.json").read_text())
    bad = tmp_path / "bad"
    (bad / "checkpoints").mkdir(parents=True)
    os.link(RunDir(out).latest_checkpoint(), bad / "checkpoints" / "step-00000003.pt")
    write_json(bad / "run.json", {**info, "config": {**info["config"], "encoder_layers": 34}})
    with pytest.raises(UserError, match="day_encoder weights do not fit the configured architecture"):
        load_predictor(bad)
    write_json(bad / "run.json", {**info, "config": {**info["config"], "decoder_width": 2}})
    with pytest.raises(UserError, match="run.json: the run's config does not fit.*decoder_width"):
        load_predictor(bad)
    write_json(bad / "run.json", {**info, "kind": "segmentation"})
    with pytest.raises(UserError, match="no depth predictor for runs of kind 'segmentation'"):
        load_predictor(bad)


def test_pretrained_weights_start_both_encoders(tmp_path):
    from adfa.nets.day_depth import DayDepthModel

    torch.manual_seed(0)
    source = ResNetEncoder(18, fc=True)
    path = tmp_path / "resnet18.pth"
    torch.save(source.state_dict(), path)
    model = DayDepthModel(dataclasses.replace(TINY, pretrained=str(path)).architecture)
    assert torch.equal(model.day_encoder.layer4[1].conv2.weight, source.layer4[1].conv2.weight)
    assert torch.equal(model.pose_encoder.conv1.weight, torch.cat([source.conv1.weight] * 2, 1) / 2)


def test_known_poses_train_depth_alone_and_predict_metres(tmp_path, one_thread):
    config = dataclasses.replace(TINY, steps=2, poses="vo", pose_unit_m=5.0)
    result = train_day(RunDir(tmp_path / "run"), config, WallTriplets(with_poses=True), setup("cpu"), profile="tiny")
    model = result.model.eval()
    assert model.network_names == ("day_encoder", "depth_decoder") and not hasattr(model, "pose_encoder")
    state, meta = load_checkpoint(RunDir(tmp_path / "run").latest_checkpoint(), "day-depth")
    assert {"day_encoder", "depth_decoder"} <= set(state) and not {"pose_encoder", "pose_decoder"} & set(state)
    assert meta["config"]["poses"] == "vo"
    images = WallTriplets()[0]["color"][:2]
    with torch.no_grad():
        units = 1 / (0.01 + 9.99 * model.depth_decoder(model.day_encoder(images))[0])
    torch.testing.assert_close(load_predictor(tmp_path / "run").predict_depth(images), 5.0 * units)
    with pytest.raises(UserError, match="step 1: .*'poses'"):  # known poses need a dataset that brings them
        train_day(RunDir(tmp_path / "bare"), config, WallTriplets(), setup("cpu"))


def test_the_day_depth_loader_knows_every_setting_of_train_day():
    """Inference reads a day-depth run's settings without importing the trainer: its list of the training-only
    settings must be TrainDayConfig's fields that are not architecture."""
    from adfa.nets.day_depth import TRAINING_SETTINGS, DayDepthArchitecture

    fields = {f.name for f in dataclasses.fields(TrainDayConfig)}
    architecture = {f.name for f in dataclasses.fields(DayDepthArchitecture)} - {"known_poses", "depth_unit_m"}
    assert TRAINING_SETTINGS == fields - architecture
