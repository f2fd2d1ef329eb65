"""Teleoperation: the input interface, recorded scripts, the monitor, devices, replayed attempts, the command."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills.execution.robot import Observation
from cogskills.memory import SkillMemory
from cogskills.validation import ValidationError
from missions.teleop import (
    FULL_SCALE_TOOL,
    Command,
    Gamepad,
    GamepadMapping,
    InputDevice,
    InputRecorder,
    Keyboard,
    Monitor,
    ScriptedInput,
    SimulatedOperator,
    TeleopSession,
    TimedCommand,
    read_script,
    stick_response,
    write_script,
)
from scenarios.expert import phase_from_distance, regime_level
from scenarios.expert_pick import phases_from_distance
from scenarios.sensors import SensorNoise

PHASES = ("approach", "reach", "manipulation")


def _obs(t: float = 0.0, distance: float = 0.5, wrench=(0.0,) * 6, current=None) -> Observation:
    z = np.zeros(6)
    return Observation(
        time=t,
        vehicle_pose=z,
        vehicle_velocity=z,
        joint_positions=np.zeros(4),
        joint_velocities=np.zeros(4),
        ee_pose=z,
        wrench=np.asarray(wrench, float),
        distance=distance,
        current=None if current is None else np.asarray(current, float),
    )


# --------------------------------------------------------------------------- commands and scripts
def test_command_validates_its_fields():
    with pytest.raises(ValidationError, match="tool must be 4 finite numbers"):
        Command(tool=[0.0, 1.0])
    with pytest.raises(ValidationError, match="vehicle must be 4 finite numbers"):
        Command(vehicle=[0.0, math.nan, 0.0, 0.0])
    with pytest.raises(ValidationError, match="gripper must be true, false or null"):
        Command(gripper="closed")
    with pytest.raises(ValidationError, match="done must be true or false"):
        Command(done=1)
    c = Command(tool=[0.01, 0, 0, 0], gripper=True)
    assert c == Command(tool=[0.01, 0, 0, 0], gripper=True) and c != Command(tool=[0.01, 0, 0, 0])
    assert not c.same_motion(Command(tool=[0.01, 0, 0, 0]))  # a gripper change is never "the same"
    assert Command(tool=[0.01, 0, 0, 0]).same_motion(Command(tool=[0.01, 0, 0, 0]))


@pytest.mark.parametrize(
    "line,match",
    [
        ("not json", r"s\.jsonl:2: not JSON"),
        ('{"t": 1, "tol": [0, 0, 0, 0]}', r"s\.jsonl:2: unknown keys \['tol'\]"),
        ('{"tool": [0, 0, 0, 0]}', r"s\.jsonl:2: the input has no time 't'"),
        ('{"t": -1}', r"s\.jsonl:2: 't' must be a time from 0 to 1e\+07 s \(MAX_TIME_S\), got -1"),
        ('{"t": 0.5, "tool": [0, 0, 0]}', r"s\.jsonl:2: tool must be 4 finite numbers"),
        ('{"t": 0.5, "gripper": "yes"}', r"s\.jsonl:2: gripper must be true, false or null"),
        ('{"t": 0.5}\n{"t": 0.2}', r"s\.jsonl:3: t=0\.2 comes before the previous line's t=0\.5"),
        ('{"t": 0.5}\n{"format": "cogskills-teleop", "version": 1}', r"s\.jsonl:3: a header may only be the first"),
    ],
)
def test_bad_script_lines_name_the_file_line_and_field(tmp_path, line, match):
    p = tmp_path / "s.jsonl"
    p.write_text('{"t": 0.0}\n' + line + "\n")
    with pytest.raises(ValidationError, match=match):
        read_script(p)


def test_script_header_version_and_empty_scripts_are_refused(tmp_path):
    p = tmp_path / "h.jsonl"
    p.write_text('{"format": "cogskills-teleop", "version": 9}\n{"t": 0}\n')
    with pytest.raises(ValidationError, match="script version 9; this cogskills reads version 1"):
        read_script(p)
    p.write_text('{"format": "cogskills-teleop", "version": 1}\n')
    with pytest.raises(ValidationError, match="holds no inputs"):
        read_script(p)
    with pytest.raises(ValidationError, match="no such input script"):
        read_script(tmp_path / "missing.jsonl")


def _ticks(dt: float, n: int) -> list[float]:
    t, out = 0.0, []
    for _ in range(n):  # accumulated as the robot's clock is
        out.append(t)
        t += dt
    return out


def test_scripted_input_holds_velocities_and_acts_once_on_events():
    inputs = [
        TimedCommand(0.0, Command(tool=[0.05, 0, 0, 0], gripper=False)),
        TimedCommand(0.3, Command(vehicle=[0.1, 0, 0, 0], gripper=True)),
        TimedCommand(0.6, Command(done=True)),
    ]
    dev = ScriptedInput(inputs)
    dev.start(None, 0.1)
    got = [dev.poll(t, _obs(t), None) for t in _ticks(0.1, 8)]
    assert [c.tool[0] for c in got[:3]] == [0.05] * 3 and got[3].tool[0] == 0.0
    assert [c.vehicle[0] for c in got[3:6]] == [0.1] * 3
    assert [c.gripper for c in got[:5]] == [False, None, None, True, None]
    assert [c.done for c in got[:7]] == [False] * 6 + [True]


def test_a_script_without_an_end_reports_done_after_its_last_line():
    dev = ScriptedInput([TimedCommand(0.0, Command(tool=[0.01, 0, 0, 0])), TimedCommand(0.2, Command())])
    dev.start(None, 0.1)
    assert [dev.poll(t, _obs(t), None).done for t in _ticks(0.1, 3)] == [False, False, True]


_vec = st.lists(st.sampled_from([0.0, 0.02, -0.05, 0.1]), min_size=4, max_size=4)
_cmds = st.builds(
    lambda v, w, g: Command(vehicle=v, tool=w, gripper=g), _vec, _vec, st.sampled_from([None, None, None, True, False])
)


@given(st.lists(_cmds, min_size=1, max_size=40), st.sampled_from([0.05, 0.1]))
def test_recording_then_replaying_gives_the_same_command_every_tick(cmds, dt):
    """Oracle: the live device's own command sequence, tick by tick."""

    class Live:
        name = "live"

        def start(self, world, dt):
            self.i = 0

        def poll(self, t, obs, reading):
            c = cmds[self.i] if self.i < len(cmds) else Command(done=True)
            self.i += 1
            return c

        def feedback(self, reading):
            pass

        def close(self):
            pass

    rec = InputRecorder(Live(), "unused.jsonl", {"task": "pick"})
    rec.start(None, dt)
    ticks = _ticks(dt, len(cmds))
    live = [rec.poll(t, _obs(t), None) for t in ticks]
    buf = io.StringIO(rec.script())
    header, inputs = read_script(buf)
    assert header["task"] == "pick" and header["dt"] == dt and header["device"] == "live"
    dev = ScriptedInput(inputs, header)
    dev.start(None, dt)
    replay = [dev.poll(t, _obs(t), None) for t in ticks]
    for a, b in zip(live, replay[:-1]):
        assert a == b
    last = replay[-1]
    assert np.array_equal(last.vehicle, live[-1].vehicle) and last.gripper == live[-1].gripper
    assert last.done  # the recording ended there


def test_write_script_round_trips_exact_floats(tmp_path):
    vals = [0.1 + 0.2, 1 / 3, -2.5e-7, 0.05]
    p = tmp_path / "x.jsonl"
    write_script(p, {"task": "valve", "world": {"seed": 4}}, [TimedCommand(0.1 * 3, Command(tool=vals))])
    header, (item,) = read_script(p)
    assert header["world"] == {"seed": 4} and header["format"] == "cogskills-teleop"
    assert item.t == 0.1 * 3 and item.command.tool.tolist() == vals


# --------------------------------------------------------------------------- devices
class FakeJoystick:
    def __init__(self):
        self.axes = [0.0] * 6
        self.buttons = [0] * 8
        self.rumbled: list[tuple[float, float, int]] = []

    def get_numaxes(self):
        return len(self.axes)

    def get_numbuttons(self):
        return len(self.buttons)

    def get_axis(self, i):
        return self.axes[i]

    def get_button(self, i):
        return self.buttons[i]

    def rumble(self, low, high, ms):
        self.rumbled.append((low, high, ms))
        return True

    def stop_rumble(self):
        pass


@given(st.floats(-1, 1), st.floats(0, 0.5), st.floats(0, 1))
def test_stick_response_is_odd_bounded_and_zero_in_the_dead_zone(a, dz, expo):
    f = stick_response(a, dz, expo)
    assert -1.0 <= f <= 1.0
    assert stick_response(-a, dz, expo) == pytest.approx(-f, abs=1e-12)
    if abs(a) <= dz:
        assert f == 0.0
    assert stick_response(1.0, dz, expo) == pytest.approx(1.0)
    # monotone: more deflection never gives less command
    assert stick_response(min(1.0, abs(a) + 0.01), dz, expo) >= abs(f) - 1e-12


def test_gamepad_maps_sticks_modes_buttons_and_rumbles_once_per_contact():
    js = FakeJoystick()
    pad = Gamepad(joystick=js, mapping=GamepadMapping(deadzone=0.1, expo=0.0))
    assert isinstance(pad, InputDevice)
    pad.start(None, 0.1)
    js.axes[1] = -1.0  # left stick pushed forward
    js.axes[3] = 0.55  # right stick right: yaw to starboard
    c = pad.poll(0.0, _obs(), None)
    assert c.vehicle[0] == pytest.approx(0.25) and c.vehicle[3] == pytest.approx(-0.5 * 0.25)
    assert not c.tool.any()
    js.buttons[5] = 1  # tool mode
    c = pad.poll(0.1, _obs(), None)
    assert not c.vehicle.any() and c.tool[0] == pytest.approx(FULL_SCALE_TOOL[0])
    assert c.tool[3] == pytest.approx(-0.5 * FULL_SCALE_TOOL[3])
    js.buttons[4] = 1  # fine
    assert pad.poll(0.2, _obs(), None).tool[0] == pytest.approx(0.3 * FULL_SCALE_TOOL[0])
    js.buttons[0] = 1  # A held over three ticks: one close
    grips = [pad.poll(0.3 + 0.1 * i, _obs(), None).gripper for i in range(3)]
    assert grips == [True, None, None]
    js.buttons[7] = 1
    assert pad.poll(0.6, _obs(), None).done
    for contact in (False, True, True, False, True):
        pad.feedback(type("R", (), {"contact": contact})())
    assert js.rumbled == [(0.4, 0.9, 250)] * 2 and pad.rumbles == 2


def test_gamepad_refuses_a_pad_that_lacks_the_mapped_controls():
    js = FakeJoystick()
    js.buttons = [0] * 4
    with pytest.raises(ValidationError, match="has 6 axes and 4 buttons; the mapping needs axis 4 and button 7"):
        Gamepad(joystick=js).start(None, 0.1)
    with pytest.raises(ValidationError, match="deadzone"):
        Gamepad(mapping=GamepadMapping(deadzone=1.5))


def test_gamepad_opens_the_pad_pygame_sees_or_says_there_is_none(monkeypatch):
    pygame = pytest.importorskip("pygame", reason="pygame is not installed: pip install 'cogskills[teleop]'")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    pygame.joystick.init()
    if pygame.joystick.get_count() == 0:  # CI: no pad plugged in
        with pytest.raises(ValidationError, match="no gamepad found"):
            Gamepad().start(None, 0.1)
    else:  # a developer's pad
        pad = Gamepad()
        pad.start(None, 0.1)
        assert isinstance(pad.poll(0.0, _obs(), None), Command)
        pad.close()


def test_keyboard_maps_held_and_pressed_keys():
    import pybullet

    down, hit = pybullet.KEY_IS_DOWN, pybullet.KEY_WAS_TRIGGERED
    kb = Keyboard(events=lambda: {})
    c = kb.command_from({pybullet.B3G_UP_ARROW: down, ord("e"): down, ord("u"): down})
    assert c.vehicle.tolist() == [0.25, 0.0, 0.0, -0.25] and c.tool[2] == FULL_SCALE_TOOL[2]
    c = kb.command_from({ord("I"): down, pybullet.B3G_SHIFT: down, ord("c"): hit})
    assert c.tool[0] == pytest.approx(0.3 * FULL_SCALE_TOOL[0]) and c.gripper is True
    assert kb.command_from({ord("v"): down}).gripper is None  # held, not pressed: no change
    assert kb.command_from({pybullet.B3G_RETURN: hit}).done
    assert kb.command_from({pybullet.B3G_BACKSPACE: hit}).abort


def test_keyboard_needs_the_gui():
    with TeleopSession("pick", seed=3) as s:
        with pytest.raises(ValidationError, match="keyboard input needs the PyBullet GUI"):
            Keyboard().start(s.world, s.dt)


# --------------------------------------------------------------------------- monitor
@given(st.lists(st.floats(0.0, 0.5), min_size=1, max_size=30), st.floats(0, 12), st.floats(0, 8))
def test_monitor_shows_what_the_labelling_functions_say(ds, force, cur):
    mon = Monitor(phases_from_distance, regime_level, contact_force=3.0)
    readings = [
        mon.update(_obs(0.1 * i, d, (0.0, force, 0.0, 0, 0, 0), (0.0, -cur, 0.0)), 0.1 * i) for i, d in enumerate(ds)
    ]
    assert [r.phase for r in readings] == list(phases_from_distance(np.array(ds)))
    assert all(r.force == pytest.approx(force) and r.contact == (force > 3.0) for r in readings)
    assert {r.level for r in readings} == {regime_level(np.array([0.0, -cur, 0.0]))}
    a = mon.arrays()
    assert a["distance"].tolist() == ds and a["phase"].tolist() == [r.phase for r in readings]
    assert not mon.drawing
    json.dumps(readings[-1].to_json())


def test_the_valve_monitor_is_not_monotone_like_its_labels():
    mon = Monitor(phase_from_distance, regime_level)
    got = [mon.update(_obs(distance=d), 0.0).phase for d in (0.5, 0.1, 0.01, 0.1)]
    assert got == list(phase_from_distance(np.array([0.5, 0.1, 0.01, 0.1])))
    assert got[-1] == "reach"


# --------------------------------------------------------------------------- replayed attempts
def _record(tmp, task, seed, **opts):
    path = tmp / f"{task}_{seed}.jsonl"
    with TeleopSession(task, seed=seed, operator="sim", **opts) as s:
        live = s.run(InputRecorder(SimulatedOperator(seed), path, {**s.header(), "attempt_seed": seed}))
    return path, live


@pytest.fixture(scope="module")
def valve_run(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("valve"), "valve", 1)


@pytest.fixture(scope="module")
def pick_run(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("pick"), "pick", 4, object="box", grasp="top")


def _phase_order(phase: np.ndarray) -> list[str]:
    first = {p: int(np.argmax(phase == p)) for p in PHASES if (phase == p).any()}
    return sorted(first, key=first.get)


@pytest.mark.parametrize(
    "run,task,opts", [("valve_run", "valve", {}), ("pick_run", "pick", {"object": "box", "grasp": "top"})]
)
def test_a_replayed_script_gives_the_same_labelled_demonstration_and_is_stored(request, tmp_path, run, task, opts):
    path, live = request.getfixturevalue(run)
    header, _ = read_script(path)
    assert header["task"] == task and header["world"]["seed"] == live.demonstration.meta["seed"]
    with TeleopSession(task, seed=header["world"]["seed"], **opts) as s:
        replay = s.run(ScriptedInput.from_file(path), seed=header["attempt_seed"])
    demo = replay.demonstration
    assert replay.reason == "done" and replay.success and live.success
    assert demo == live.demonstration  # same content hash: samples, labels, phases, features
    assert _phase_order(demo.phase) == list(PHASES) and demo.phase[0] == "approach"
    assert replay.monitor["phase"].tolist() == demo.phase.tolist()  # what the pilot saw is what is stored
    assert demo.source.startswith("teleop:") and demo.meta["input"] == "script"
    assert demo.meta["success"] is True and demo.meta["reason"] == "done"
    # the pick teacher also labels the object's pose (the trainers learn the grasp point in its frame),
    # the pick streams carry the robot's sensed extras (detected object, its size, jaw opening, F/T load),
    # the valve streams the F/T wrench (the contact the valve skill's switch is fitted from)
    assert set(demo.features) == {"theta", "laser", "distance", "current"} | (
        {"object_pose", "target", "extent", "jaw", "load"} if task == "pick" else {"wrench"}
    )
    url = f"sqlite:///{tmp_path / 'm.db'}"
    with SkillMemory(url) as m:
        res = m.register([demo])
        (back,) = list(m.iter_demonstrations(ids=list(res.ids)))
    assert back == demo and back.meta["operator"] == "" and back.source == demo.source


def test_the_valve_demonstration_carries_the_experts_labels(valve_run):
    from scenarios.expert import DOF_NAMES, record_valve

    _, live = valve_run
    demo = live.demonstration
    (expert,) = record_valve(1, current="none", seed=1, valve=1)
    assert demo.dof_names == expert.dof_names == DOF_NAMES
    assert demo.angular.tolist() == expert.angular.tolist()
    assert {k: v.shape[1] for k, v in demo.features.items()} == {k: v.shape[1] for k, v in expert.features.items()}
    assert demo.regime is not None and demo.meta["regime_level"] == "none"
    assert demo.meta["strategy"] == "perpendicular" and demo.meta["operator"] == "sim"
    assert live.summary["max_force"] > 3.0 and live.summary["contact_time"] > 0


def test_a_hand_written_script_drives_the_world(tmp_path):
    p = tmp_path / "hand.jsonl"
    p.write_text('{"t": 0.0, "tool": [0.0, 0.0, 0.05, 0.0], "gripper": true}\n{"t": 0.5}\n{"t": 1.0, "done": true}\n')
    # the script's motion alone: exact navigation (the filter's start error and its corrections
    # move the recorded tip by millimetres; tests/scenarios/test_robot_estimates.py covers them)
    with TeleopSession("pick", seed=3, noise=SensorNoise().exact_navigation()) as s:
        z0 = s.robot.sense().ee_pose[2]
        a = s.run(ScriptedInput.from_file(p))
        assert s.robot.arm.jaw_closed
    d = a.demonstration
    assert a.reason == "done" and d.n_samples == 21 and d.duration == pytest.approx(1.0)
    rise = d.x[:, 6] - z0
    assert 0.01 < rise[10] < 0.03 and rise[-1] == pytest.approx(rise[11], abs=0.003)


def test_an_aborted_attempt_is_not_kept(tmp_path):
    p = tmp_path / "abort.jsonl"
    p.write_text('{"t": 0.0}\n{"t": 0.3, "abort": true}\n')
    with TeleopSession("pick", seed=3) as s:
        a = s.run(ScriptedInput.from_file(p))
    assert a.reason == "abort" and not a.kept and a.demonstration.n_samples == 7


def test_session_input_is_checked():
    with pytest.raises(ValidationError, match="unknown teleoperation task 'push'"):
        TeleopSession("push")
    with pytest.raises(ValidationError, match=r"unknown valve world options \['object'\]"):
        TeleopSession("valve", object="box")
    with TeleopSession("pick", seed=3) as s:
        with pytest.raises(ValidationError, match="device must implement missions.teleop.InputDevice"):
            s.run(object())
    with pytest.raises(ValidationError, match="demonstrates pick-ups, not 'push'"):
        with TeleopSession("pick", seed=3, action="push", grasp="front") as s:
            s.run(SimulatedOperator(0))


# --------------------------------------------------------------------------- screenshots
def _xwd(img: np.ndarray, *, byte_order: int, bpp: int, ncolors: int = 3, pad: int = 4) -> bytes:
    """An X Window Dump of ``img`` written field by field (the oracle of the decoder)."""
    import struct

    h, w, _ = img.shape
    step = bpp // 8
    bpl = w * step + pad
    name = b"root\0"
    header = struct.pack(
        ">25I",
        100 + len(name),
        7,
        2,
        24,
        w,
        h,
        0,
        byte_order,
        32,
        byte_order,
        32,
        bpp,
        bpl,
        4,
        0xFF0000,
        0xFF00,
        0xFF,
        8,
        256,
        ncolors,
        w,
        h,
        0,
        0,
        0,
    )
    rows = bytearray()
    for y in range(h):
        for x in range(w):
            v = (int(img[y, x, 0]) << 16) | (int(img[y, x, 1]) << 8) | int(img[y, x, 2])
            rows += v.to_bytes(step, "little" if byte_order == 0 else "big")
        rows += b"\x7f" * pad
    return header + name + b"\x01" * (12 * ncolors) + bytes(rows)


@pytest.mark.parametrize("byte_order,bpp", [(0, 32), (1, 32), (0, 24), (1, 24)])
def test_decode_xwd_reads_true_colour_dumps(byte_order, bpp):
    from missions.teleop import decode_xwd

    img = np.random.default_rng(5).integers(0, 256, (7, 9, 3)).astype(np.uint8)
    np.testing.assert_array_equal(decode_xwd(_xwd(img, byte_order=byte_order, bpp=bpp)), img)
    with pytest.raises(ValidationError, match="cut short"):
        decode_xwd(_xwd(img, byte_order=byte_order, bpp=bpp)[:-40])


def test_decode_xwd_refuses_other_dumps():
    from missions.teleop import decode_xwd

    img = np.zeros((2, 2, 3), np.uint8)
    with pytest.raises(ValidationError, match="unsupported XWD pixel size 16"):
        decode_xwd(
            _xwd(img, byte_order=0, bpp=32)[:44] + (16).to_bytes(4, "big") + _xwd(img, byte_order=0, bpp=32)[48:]
        )
    with pytest.raises(ValidationError, match="at least 100 header bytes"):
        decode_xwd(b"\0" * 10)
