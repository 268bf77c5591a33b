"""Visualization: the HTML replay in a real headless Chromium, the live meshcat
server, meshes of the UR5 and the Panda, missing meshes, and the CLI flags.

The browser test needs Debian's ``chromium`` and the ``playwright`` package;
without them it fails (it never skips).
"""

import colorsys
import io
import os
import shutil
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from hybrid_impedance import viz
from hybrid_impedance.cli import main
from hybrid_impedance.errors import URDFError
from hybrid_impedance.experiment.run import run_experiment
from hybrid_impedance.robot import example_robot_data_dir, load_urdf
from hybrid_impedance.schema.config import load_config

from .conftest import PAPER, PUMA

CHROMIUM_FLAGS = ["--disable-gpu", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--no-first-run"]
VISUALS = ["base_link_0", "link1_0", "link2_0", "tool_0"]  # the PUMA URDF's visuals


def _short_config(tmp_path, duration=0.6, **robot):
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    cfg["robot"].update(robot)
    cfg["simulation"]["duration"] = duration
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def with_nn_view():
    """The paper's with-NN case, full length (3 s): the tool presses the wall throughout."""
    runs = run_experiment(load_config(PAPER), ["with_nn"])
    return viz.CaseView.from_case_run(runs["with_nn"])


def _chromium() -> str:
    exe = os.environ.get("HIC_CHROMIUM") or shutil.which("chromium")
    assert exe, "Debian's chromium is not installed (apt-get install chromium); .ci/run installs it"
    return exe


def _classes(png: bytes) -> dict[str, float]:
    """Fractions of screenshot pixels by colour class (hue/saturation, robust to shading)."""
    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255.0
    flat = rgb.reshape(-1, 3)
    hsv = np.array([colorsys.rgb_to_hsv(*p) for p in flat[::3]])  # every 3rd pixel is plenty
    h, s, v = hsv[:, 0] * 360, hsv[:, 1], hsv[:, 2]
    return {
        # URDF material "orange" (0.95, 0.5, 0.1) of link1, lit.
        "arm_orange": float(np.mean((h > 15) & (h < 40) & (s > 0.6) & (v > 0.35))),
        # The wall patch (0.2, 0.45, 0.95) at opacity 0.35 over the light background:
        # a pale, not saturated, blue.
        "wall_blue": float(np.mean((h > 205) & (h < 235) & (s > 0.12) & (s < 0.7))),
        "opaque_blue": float(np.mean((h > 205) & (h < 235) & (s >= 0.7))),
        "force_red": float(np.mean(((h > 330) | (h < 5)) & (s > 0.6) & (v > 0.3))),
        "grey_light": float(np.mean(s < 0.1)),
        "luma_std": float(np.std(flat @ [0.299, 0.587, 0.114])),
    }


def test_html_replay_draws_arm_and_wall_in_headless_chromium(with_nn_view, tmp_path):
    from playwright.sync_api import sync_playwright

    page_path = viz.write_html(with_nn_view, tmp_path / "with_nn.html")
    text = page_path.read_text()
    # Standalone: everything inline, nothing fetched from a server.
    assert "<script src=" not in text and "http://" not in text.split("<script>")[0]
    t_end = float(with_nn_view.t[-1])
    robot = "['meshcat','hic','robot']"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium(), args=CHROMIUM_FLAGS,
                                    chromium_sandbox=False)
        try:
            page = browser.new_page(viewport={"width": 800, "height": 600})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_path.as_uri())
            # The WebGL scene is up when the arm's meshes are in meshcat's scene tree
            # and the replay is loaded.
            page.wait_for_function(
                f"() => typeof viewer !== 'undefined' && viewer.renderer.getContext() && "
                f"viewer.scene_tree.find({robot}.concat(['visuals'])).object.children.length"
                f" >= {len(VISUALS)} && viewer.animator.actions.length > 0", timeout=30000)
            names = page.evaluate(
                f"() => Object.keys(viewer.scene_tree.find({robot}.concat(['visuals'])).children)")
            assert sorted(names) == sorted(VISUALS)
            duration = page.evaluate("() => viewer.animator.duration")
            assert duration == pytest.approx(t_end, abs=0.05)

            def shot(hide=None):
                js = (f"() => {{ viewer.animator.pause(); viewer.animator.seek({t_end});"
                      "['robot', 'wall'].forEach(n => viewer.scene_tree.find("
                      "['meshcat', 'hic', n]).object.visible = true);")
                if hide:
                    js += f"viewer.scene_tree.find(['meshcat', 'hic', '{hide}']).object.visible" \
                          " = false;"
                js += "viewer.set_dirty(); }"
                page.evaluate(js)
                page.wait_for_timeout(400)  # a few animation frames
                return page.screenshot()

            png = shot()
            (tmp_path / "replay.png").write_bytes(png)  # for a human, when this fails
            full, no_arm, no_wall = _classes(png), _classes(shot("robot")), _classes(shot("wall"))
        finally:
            browser.close()
    assert not errors, errors
    # Not a blank page: a lit 3D scene with contrast.
    assert full["luma_std"] > 0.05
    assert 0.3 < full["grey_light"] < 0.98
    # The arm: its orange link covers a visible part of the view and goes when hidden.
    assert full["arm_orange"] > 0.005, full
    assert no_arm["arm_orange"] < 0.1 * full["arm_orange"], (full, no_arm)
    # The wall: translucent (pale blue, never the opaque colour) over a large area,
    # and it is the wall that makes it.
    assert full["wall_blue"] > 0.02, full
    assert full["opaque_blue"] < 0.2 * full["wall_blue"], full
    assert no_wall["wall_blue"] < 0.2 * full["wall_blue"], (full, no_wall)
    # The force arrow at the end (10 N on the wall) is drawn.
    assert full["force_red"] > 0.0005, full


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _http_status(url: str) -> int:
    with urllib.request.urlopen(url, timeout=5) as r:
        return r.status


def test_live_view_serves_scene_with_arm_objects(with_nn_view):
    port = _free_port()
    short = viz.CaseView(with_nn_view.name, with_nn_view.robot, *(
        getattr(with_nn_view, k)[:400] for k in ("t", "q", "p_tool", "p_ref", "f_tool")),
        with_nn_view.wall_point, with_nn_view.wall_normal, with_nn_view.wall_tangent)
    live = viz.LiveView(port=port)
    try:
        assert live.port == port and live.url == f"http://127.0.0.1:{port}/static/"
        seconds = live.play(short, speed=4.0)  # 0.4 s of motion
        assert 0.05 < seconds < 5
        assert _http_status(live.url) == 200
        with urllib.request.urlopen(live.url, timeout=5) as r:
            assert b"meshcat" in r.read().lower()
        paths = live.scene_paths()
        for name in VISUALS:
            assert f"/meshcat/hic/robot/visuals/{name}" in paths
        for name in ("wall", "force/shaft", "force/head", "reference", "tool_path"):
            assert f"/meshcat/hic/{name}" in paths
    finally:
        live.close()
    assert live.proc.poll() is not None
    with pytest.raises(urllib.error.URLError):
        _http_status(live.url)


def test_offline_page_is_what_the_meshcat_server_builds(with_nn_view):
    """The --html page is built without a server; it must equal meshcat's own
    static page for the same commands."""
    import meshcat

    recorder = viz.html._SceneRecorder()
    with viz.LiveView() as live:
        class Both:
            def send(self, command):
                recorder.send(command)
                live.vis.window.send(command)

        vis = meshcat.Visualizer(window=Both())
        scene = viz.drawing.Scene(vis, with_nn_view)
        scene.set_camera()
        vis.set_animation(scene.animate(), play=True, repetitions=3)
        served = live.vis.static_html()
    offline = recorder.get_scene()
    assert len(offline) > 10**6 and offline == served


def test_live_view_port_in_use():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        # Asked for a busy port: a clear error naming it.
        with pytest.raises(viz.VizError, match=f"port {port} is in use"):
            viz.LiveView(port=port)
    # No port asked: the default 7000 is taken (by us, or already by someone), so
    # the server moves to another free one.
    with socket.socket() as s7000:
        try:
            s7000.bind(("127.0.0.1", 7000))
            s7000.listen()
        except OSError:
            pass  # already in use: what this checks
        with viz.LiveView() as live:
            assert live.port != 7000
            assert _http_status(live.url) == 200


def test_cli_viz_and_html(tmp_path, capsys):
    out = tmp_path / "run"
    cfg = _short_config(tmp_path)
    assert main([str(cfg), "--out", str(out), "--viz", "--speed", "20", "--html",
                 "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert "meshcat live view: http://127.0.0.1:" in printed
    assert "playing without_nn" in printed and "playing with_nn" in printed
    url = printed.split("meshcat live view: ")[1].split()[0]
    with pytest.raises(urllib.error.URLError):  # the server is shut down afterwards
        _http_status(url)
    for case in ("without_nn", "with_nn"):
        page = (out / f"{case}.html").read_text()
        cmds = viz.scene_commands(page)
        paths = {c["path"] for c in cmds if c["type"] == "set_object"}
        assert {f"/meshcat/hic/robot/visuals/{n}" for n in VISUALS} <= paths
        anim = [c for c in cmds if c["type"] == "set_animation"]
        assert len(anim) == 1
        # The replay lasts as long as the run (0.6 s, 600 samples at 1 ms).
        times = [k["time"] for a in anim[0]["animations"] for tr in a["clip"]["tracks"]
                 for k in tr["keys"]]
        assert max(times) == pytest.approx(0.599, abs=1e-9)


def test_cli_rejects_viz_options_without_viz(tmp_path, capsys):
    cfg = _short_config(tmp_path)
    assert main([str(cfg), "--out", str(tmp_path / "o"), "--speed", "2"]) == 2
    assert "--speed/--viz-port/--viz-host: only apply with --viz" in capsys.readouterr().err
    assert main([str(cfg), "--out", str(tmp_path / "o"), "--viz", "--speed", "0"]) == 2
    assert "--speed: must be positive" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _missing_mesh_urdf(tmp_path) -> Path:
    text = PUMA.read_text().replace('<geometry><sphere radius="0.02"/></geometry>',
                                    '<geometry><mesh filename="meshes/tool.stl"/></geometry>')
    path = tmp_path / "puma_mesh.urdf"
    path.write_text(text)
    return path


def test_missing_mesh_is_a_clear_urdf_error(tmp_path, capsys):
    urdf = _missing_mesh_urdf(tmp_path)
    robot = load_urdf(urdf, "tool")  # the simulation itself needs no mesh
    with pytest.raises(URDFError, match=r"mesh file 'meshes/tool.stl' not found"):
        viz.load_visual_model(robot)
    # The CLI says so before simulating anything, in one line, and writes nothing.
    cfg = _short_config(tmp_path, urdf=str(urdf))
    out = tmp_path / "run"
    assert main([str(cfg), "--out", str(out), "--html"]) == 2
    err = capsys.readouterr().err
    assert "mesh file 'meshes/tool.stl' not found" in err and err.count("\n") == 1
    assert not out.exists() and not out.with_name("run.partial").exists()


@pytest.mark.parametrize("urdf,tool,locked,nmesh", [
    ("ur_description/urdf/ur5_robot.urdf", "tool0", [], 7),
    ("panda_description/urdf/panda.urdf", "panda_hand",
     ["panda_finger_joint1", "panda_finger_joint2"], 11),
])
def test_example_robot_data_arms_drawn_with_meshes(urdf, tool, locked, nmesh):
    share = example_robot_data_dir()
    # No package dir given: a URDF of example-robot-data finds its meshes anyway.
    robot = load_urdf(share / "example-robot-data" / "robots" / urdf, tool,
                      locked_joints=locked)
    model, geom = viz.load_visual_model(robot)
    assert model.nq == robot.n and geom.ngeoms == nmesh
    N = 40
    t = np.arange(N) * 0.01
    q = np.linspace(-0.2, 0.2, N)[:, None] + np.zeros(robot.n)
    p = np.array([robot.tool_pose(qk).translation for qk in q])
    f = np.tile([0.0, 0.0, -5.0], (N, 1))
    view = viz.CaseView("mesh", robot, t, q, p, p, f, p[0], np.array([0.0, 0.0, 1.0]))
    cmds = viz.scene_commands(viz.render_html(view))
    meshes = [c for c in cmds if c["type"] == "set_object"
              and c["path"].startswith("/meshcat/hic/robot/visuals/")]
    assert len(meshes) == nmesh
    # Every visual is its Collada mesh file's content, not a placeholder primitive.
    for c, g in zip(meshes, geom.geometryObjects):
        obj = c["object"]["object"]
        assert obj["type"] == "_meshfile_object" and obj["format"] == "dae"
        assert obj["data"] == Path(g.meshPath).read_text()
    # The replayed tool path ends where forward kinematics puts the tool.
    data = model.createData()
    pin.framesForwardKinematics(model, data, q[-1])
    fid = model.getFrameId(tool)
    assert np.allclose(data.oMf[fid].translation, p[-1], atol=1e-9)


def test_cli_import_loads_no_visualization():
    code = ("import sys, hybrid_impedance.cli, hybrid_impedance.experiment.run; "
            "print('meshcat' in sys.modules, 'matplotlib' in sys.modules, "
            "'hybrid_impedance.viz' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert out.stdout.split() == ["False", "False", "False"], out.stderr


def test_caseview_rejects_bad_shapes(with_nn_view):
    with pytest.raises(viz.VizError, match="p_tool must be"):
        viz.CaseView("x", with_nn_view.robot, with_nn_view.t, with_nn_view.q,
                     with_nn_view.p_tool[:, :2], with_nn_view.p_ref, with_nn_view.f_tool,
                     with_nn_view.wall_point, with_nn_view.wall_normal)


def test_frame_samples():
    t = np.arange(3000) * 1e-3
    k = viz.drawing._frame_samples(t, 30.0)
    assert k[0] == 0 and k[-1] == 2999 and len(k) == 91
    assert np.allclose(np.diff(t[k])[:-1], 1 / 30, atol=1e-3)
    assert viz.drawing._frame_samples(t[:1], 30.0).tolist() == [0]  # a run that stopped at once
    assert viz.drawing._frame_samples(t, 1.0 / 0.5).tolist() == [0, 500, 1000, 1500, 2000, 2500,
                                                                  2999]
