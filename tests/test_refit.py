"""The synthesis-error watch: a jump held for HOLD frames asks for a re-fit; slow growth, a
short spike (a blink) or the first frames after a keyframe do not."""

from __future__ import annotations

from codec.encoding.refit import HOLD, JUMP, WINDOW, SynthesisErrorWatch


def run(errors):
    watch = SynthesisErrorWatch()
    return [watch.observe(e) for e in errors]


def test_slow_growth_is_no_jump():
    # the error of a face turning away from the keyframe's view: 6 -> 30 over 100 frames
    assert not any(run([6 + 0.24 * i for i in range(100)]))


def test_a_held_jump_asks_for_a_refit_on_its_hold_th_frame():
    verdicts = run([10.0] * WINDOW + [10.0 * JUMP * 1.5] * HOLD)
    assert not any(verdicts[:-1]) and verdicts[-1]


def test_a_blink_is_no_jump():
    assert not any(run([10.0] * WINDOW + [10.0 * JUMP * 1.5] * (HOLD - 1) + [10.0] * WINDOW))


def test_no_verdict_before_the_window_is_full_or_without_a_measurement():
    assert not any(run([5.0] * (WINDOW - 1) + [50.0] * HOLD))
    assert not any(run([10.0] * WINDOW + [None] * 10))


def test_reset_starts_over():
    watch = SynthesisErrorWatch()
    for e in [10.0] * WINDOW + [30.0] * (HOLD - 1):
        watch.observe(e)
    watch.reset()
    assert not watch.observe(30.0)


def test_the_render_is_off_while_the_error_jumps_and_on_again_after():
    watch = SynthesisErrorWatch()
    for e in [10.0] * WINDOW:
        watch.observe(e)
    assert not watch.off
    watch.observe(10.0 * JUMP * 1.5)
    assert watch.off                       # one jumped frame: off, though no re-fit yet
    watch.observe(10.0)
    assert not watch.off


def test_relearning_keeps_the_verdict_until_a_frame_is_judged_and_reset_clears_it():
    watch = SynthesisErrorWatch()
    for e in [10.0] * WINDOW + [30.0] * HOLD:
        watch.observe(e)
    watch.relearn()                        # a re-fit was due and found no face
    assert watch.off
    for e in [30.0] * WINDOW:              # the new level is learned: no jump, no longer off
        assert not watch.observe(e)
    assert watch.observe(30.0) is False and not watch.off
    watch.observe(30.0 * JUMP * 1.5)
    assert watch.off
    watch.reset()
    assert not watch.off
