"""Game-pad mapping (§3.5.2): RT gating, presses, LT, bumper driving, bad layouts."""

import math

import pytest
from ess.config import load_config
from ess.control import Joy, JoyError, Teleop

CFG = load_config().teleop


def pad(held=(), linear=0.0, angular=0.0):
    return Teleop(CFG).joy_of(set(held), linear, angular)


def test_xbox_360_default_layout():
    j = pad({"a", "rt"})
    assert j.buttons[0] == 1 and j.axes[5] == -1.0 and j.axes[2] == 1.0  # joy driver's layout
    assert len(j.buttons) == 8 and len(j.axes) == 6


def test_rt_gates_the_buttons_and_a_press_counts_once():
    t = Teleop(CFG)
    assert t.update(pad({"x"})).pressed == frozenset()  # without RT: nothing
    assert t.update(pad({"rt"})).pressed == frozenset()
    assert t.update(pad({"rt", "x"})).pressed == {"x"}
    assert t.update(pad({"rt", "x"})).pressed == frozenset()  # still held: no new press
    assert t.update(pad({"rt"})).pressed == frozenset()
    assert t.update(pad({"rt", "a", "y", "start", "b"})).pressed == {"a", "y", "start", "b"}


def test_untouched_trigger_reads_zero_and_is_not_held():
    t = Teleop(CFG)
    j = pad({"x"})
    j.axes[5] = 0.0  # the joy driver's value before a trigger is first touched
    assert t.update(j).pressed == frozenset()
    j.axes[5] = -0.6
    assert t.update(j).pressed == frozenset()  # X was already held: no new press
    assert not t.update(pad()).manual


def test_lt_is_stop_and_teleop_while_held():
    t = Teleop(CFG)
    c = t.update(pad({"lt"}))
    assert c.stop_held and c.manual and c.drive is None and not c.released
    assert t.update(pad({"lt"})).manual
    c = t.update(pad())
    assert c.released and not c.manual


def test_bumper_and_left_stick_drive_within_the_limits():
    t = Teleop(CFG)
    c = t.update(pad({"rb"}, linear=1.0, angular=-0.5))
    turn = -0.5 * math.radians(CFG.max_angular_deg_s)
    assert c.drive == pytest.approx((CFG.max_linear_m_s, turn))
    assert t.update(pad({"lb"}, linear=0.05)).drive == (0.0, 0.0)  # inside the dead zone
    assert t.update(pad(linear=1.0)).drive is None  # no bumper: the stick does nothing
    j = pad({"lb"}, linear=1.0)
    j.axes[1] = 3.0  # a pad that overshoots is clipped to the limit
    assert t.update(j).drive[0] == pytest.approx(CFG.max_linear_m_s)


def test_short_arrays_are_a_clear_error_not_an_index_crash():
    t = Teleop(CFG)
    with pytest.raises(JoyError, match="has 3 button values, but teleop.button_start is 7"):
        t.update(Joy(axes=[1.0] * 6, buttons=[0, 0, 0]))
    with pytest.raises(JoyError, match="has 4 axis values, but teleop.axis_rt is 5"):
        t.update(Joy(axes=[1.0] * 4, buttons=[0] * 8))
    with pytest.raises(JoyError, match="non-finite"):
        t.update(Joy(axes=[float("nan")] * 6, buttons=[0] * 8))
    assert t.update(pad()).pressed == frozenset()  # and it goes on with the next message


def test_layout_comes_from_the_config():
    cfg = load_config(overrides={"teleop.button_x": 9, "teleop.axis_rt": 7}).teleop
    t = Teleop(cfg)
    j = Joy(axes=[1.0] * 8, buttons=[0] * 10)
    j.axes[7], j.buttons[9] = -1.0, 1
    assert t.update(j).pressed == {"x"}


def test_joy_script_errors_name_the_event_and_field(tmp_path):
    from ess.errors import InputError
    from ess.sim.operator_script import load_joy_script

    f = tmp_path / "joy.yaml"
    f.write_text("- {t: 10, hold: [RT, A]}\n- {t: 20, hold: [RT, Z]}\n")
    with pytest.raises(InputError, match="unknown buttons") as err:
        load_joy_script(f)
    assert "event 2.hold" in str(err.value) and str(f) in str(err.value)
    f.write_text("- {t: -1, hold: [LT]}\n")
    with pytest.raises(InputError, match="event 1.t"):
        load_joy_script(f)
    f.write_text("- {t: 5, hold: [LB], stick: [2, 0]}\n")
    with pytest.raises(InputError, match="event 1.stick"):
        load_joy_script(f)
    f.write_text("- {t: 30, hold: [LT], for: 20}\n- {t: 5, hold: [RT, A]}\n")
    events = load_joy_script(f)
    assert [e.t for e in events] == [5.0, 30.0] and events[1].end == 50.0
