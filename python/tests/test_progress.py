# compress's callbacks: progress counts grow, messages name the trials, and what a callback
# raises comes out of compress after the C++ side has unwound, leaving no file behind.

import pytest

import tamr


def test_progress_is_called_with_growing_counts(tmp_path, volume):
    calls = []
    tamr.compress(volume, tmp_path / "p.tamr", brick=16, rank=8,
                  progress=lambda phase, done, total: calls.append((phase, done, total)))
    assert calls and calls[-1][1] == calls[-1][2]
    phases = {}
    for phase, done, total in calls:
        assert 0 <= done <= total
        assert done >= phases.get(phase, 0)  # within a phase, done never goes back
        phases[phase] = done
    bricks = len(tamr.open(tmp_path / "p.tamr").info(bricks=True)["bricks"])
    assert phases == {"compressing": bricks} and bricks == 36 + 8 + 1


def test_progress_of_model_2_covers_its_hooi_passes(tmp_path, volume):
    calls = []
    tamr.compress(volume, tmp_path / "g.tamr", model="global", brick=16, rank=8,
                  progress=lambda phase, done, total: calls.append((phase, done, total)))
    hooi = [(done, total) for phase, done, total in calls if phase == "global HOOI"]
    assert {phase for phase, _, _ in calls} == {"global HOOI", "compressing"}
    assert hooi == sorted(hooi) and hooi[-1][0] == hooi[-1][1] == 2 * volume.shape[0]  # 2 passes of z slices


def test_progress_of_the_rate_distortion_mode_names_its_trials(tmp_path, volume):
    phases = []
    messages = []
    report = tamr.compress(volume, tmp_path / "p.tamr", psnr=60,
                           progress=lambda phase, done, total: phases.append(phase), message=messages.append)
    trials = sorted({p for p in phases if p.startswith("trial ")})
    assert len(trials) == len(report["trials"]) >= 1
    assert any(m.startswith("trial 1:") for m in messages)


class Stop(Exception):
    pass


@pytest.mark.parametrize("options", [dict(brick=16, rank=8), dict(brick=16, psnr=60), dict(model="global", brick=16, rank=8)],
                         ids=["bricked", "coded", "global"])
def test_an_exception_in_progress_propagates_and_writes_nothing(tmp_path, volume, options):
    calls = []

    def progress(phase, done, total):
        calls.append(done)
        if len(calls) == 3:
            raise Stop(f"stopped at {phase} {done}/{total}")

    with pytest.raises(Stop, match="stopped at"):
        tamr.compress(volume, tmp_path / "p.tamr", progress=progress, **options)
    assert len(calls) == 3  # no call after the one that raised
    assert list(tmp_path.iterdir()) == []  # no output, no temporary files
    # The module still works afterwards.
    tamr.compress(volume, tmp_path / "p.tamr", **options)
    assert tamr.open(tmp_path / "p.tamr").levels == 3


def test_an_exception_in_message_propagates(tmp_path, volume):
    def message(text):
        raise KeyError(text)

    with pytest.raises(KeyError, match="trial 1"):
        tamr.compress(volume, tmp_path / "m.tamr", psnr=60, message=message)
    assert list(tmp_path.iterdir()) == []


def test_warnings_of_the_rate_distortion_mode_are_python_warnings(tmp_path, volume):
    # One trial cannot land in the target's window [50, 51] dB: kept with a warning.
    with pytest.warns(RuntimeWarning, match="not met"):
        report = tamr.compress(volume, tmp_path / "w.tamr", brick=16, psnr=50, max_trials=1)
    assert report["target_met"] is False and report["level0_psnr"] > 51
    assert report["brick_probes"] == []  # a brick edge was given


def test_compress_from_a_callback_is_refused(tmp_path, volume):
    def progress(phase, done, total):
        tamr.compress(volume, tmp_path / "inner.tamr", rank=8)

    with pytest.raises(tamr.Error, match="callback"):
        tamr.compress(volume, tmp_path / "outer.tamr", rank=8, progress=progress)
    assert list(tmp_path.iterdir()) == []
