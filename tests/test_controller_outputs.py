"""Camera path (TUM), standard ROS messages (JointTrajectory), the ibvsplan_msgs package and the CLI options
that write them, checked against synthetic scenes with exact geometry and read back with rosbags."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from ibvsplan.core.kinematics import camera_poses
from ibvsplan.core.planner import plan
from ibvsplan.io.bag_writer import (PLAN_MSG, PLAN_MSGTYPE, TRAJECTORY_TOPIC, read_plan_bag, read_trajectory_bag,
                                    write_plan_bag)
from ibvsplan.io.camera_path_file import read_camera_path, write_camera_path
from ibvsplan.io.geometry_file import save_geometry
from ibvsplan.synthetic import axis_angle_from_rotation, paper_replica, project, random_scene, rotation_from_axis_angle
from ibvsplan.types import Camera

REPO = Path(__file__).resolve().parents[1]
MSG_FILE = REPO / "ros" / "ibvsplan_msgs" / "msg" / "ImagePointPlan.msg"


def _rot_from_quat(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


# ---------------------------------------------------------------- camera path


@pytest.mark.parametrize("seed", [0, 4])
def test_tum_camera_path_of_algorithm_a_is_the_scenes_straight_line_and_geodesic(tmp_path, seed):
    sc = random_scene(seed, m=8)
    zeta = 1.7
    p = plan(sc.geometry(zeta=zeta), "a", samples=26, margin=0, duration=5.0)
    write_camera_path(p, tmp_path / "cam.tum", sc.K)
    stamps, t, q = read_camera_path(tmp_path / "cam.tum")
    assert np.array_equal(stamps, np.round(p.t_s, 10))
    r01 = axis_angle_from_rotation(sc.R_0_from_1)
    for k, tau in enumerate(p.tau):
        assert np.abs(t[k] - zeta * tau * sc.t_0_from_1).max() < 1e-8  # translation up to zeta
        R_true = rotation_from_axis_angle(tau * r01)
        assert np.abs(_rot_from_quat(q[k]) - R_true).max() < 1e-7
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-8)
    assert np.all((q[1:] * q[:-1]).sum(axis=1) > 0)  # sign-continuous


@pytest.mark.parametrize("algorithm", ["b", "cmin"])
def test_tum_poses_reproject_the_scene_to_the_planned_pixels(algorithm):
    """Feasibility made visible: the planned camera of every sample sees the true 3D points at the plan's pixels."""
    sc = paper_replica()
    p = plan(sc.geometry(), algorithm, samples=41, margin=sc.margins)
    C, q = camera_poses(p, sc.K)
    X0 = (sc.cMo_0[:3, :3] @ sc.X_obj.T).T + sc.cMo_0[:3, 3]
    for k in range(p.T):
        R = _rot_from_quat(q[k])
        Xk = (X0 - C[k]) @ R  # frame of sample k
        uv = Xk @ sc.K.T
        assert np.abs(uv[:, :2] / uv[:, 2:3] - p.p_px[k]).max() < 1e-6
        assert np.abs(Xk[:, 2] - p.Z_rel[k]).max() < 1e-9
    # the last pose is the goal camera
    assert np.abs(C[-1] - sc.t_0_from_1).max() < 1e-9
    assert np.abs(_rot_from_quat(q[-1]) - sc.R_0_from_1).max() < 1e-9


def test_tum_without_duration_uses_tau(tmp_path):
    sc = paper_replica()
    p = plan(sc.geometry(), "cmin", samples=11, margin=sc.margins)
    write_camera_path(p, tmp_path / "c.tum", sc.K)
    lines = (tmp_path / "c.tum").read_text().splitlines()
    assert lines[0].startswith("# ibvsplan planned camera path, TUM format: timestamp tx ty tz qx qy qz qw")
    assert lines[4].split() == ["0", "0.000000000", "0.000000000", "0.000000000", "0.000000000", "0.000000000",
                                "0.000000000", "1.000000000"]
    assert read_camera_path(tmp_path / "c.tum")[0].tolist() == pytest.approx(p.tau.tolist())


# ---------------------------------------------------------------- JointTrajectory


def _bag_path(tmp_path, kind):
    return tmp_path / {"ros1": "p.bag", "sqlite3": "p_db3", "mcap": "p.mcap"}[kind]


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_joint_trajectory_read_back_with_rosbags(tmp_path, kind):
    sc = paper_replica()
    p = plan(sc.geometry(), "cmin", samples=21, margin=sc.margins, duration=4.0, derivatives=2)
    out = write_plan_bag(p, _bag_path(tmp_path, kind), kind=kind if kind != "mcap" else None, stamp_ns=1_700_000_000_000_000_000)
    tr = read_trajectory_bag(out)
    assert tr["msgtype"] == "trajectory_msgs/msg/JointTrajectory" and tr["stamp_ns"] == 1_700_000_000_000_000_000
    assert tr["joint_names"][:6] == ["0/u", "0/v", "0/Z", "1/u", "1/v", "1/Z"] and len(tr["joint_names"]) == 3 * p.m
    T, m = p.T, p.m
    pos = tr["positions"].reshape(T, m, 3)
    vel = tr["velocities"].reshape(T, m, 3)
    acc = tr["accelerations"].reshape(T, m, 3)
    assert np.array_equal(pos[..., :2], p.p_px) and np.array_equal(pos[..., 2], p.Z_rel)
    assert np.array_equal(vel[..., :2], p.p_dot_px) and np.array_equal(vel[..., 2], p.Z_dot_rel)
    assert np.array_equal(acc[..., :2], p.p_ddot_px) and np.array_equal(acc[..., 2], p.Z_ddot_rel)
    assert np.abs(tr["t"] - p.t_s).max() < 1e-9  # time_from_start (ns resolution)
    # the stock message definition is what the bag embeds, so stock tools need no package
    from ibvsplan.io.bags import open_bag

    with open_bag(out) as r:
        conns = {c.topic: c for c in r.connections}
        assert set(conns) == {TRAJECTORY_TOPIC, "/ibvsplan/plan"}
        c = conns[TRAJECTORY_TOPIC]
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
        want = ts.generate_msgdef(c.msgtype)[1] if kind == "ros1" else ts.hash_rihs01(c.msgtype)
        assert c.digest == want or (kind == "mcap" and c.digest == "")  # rosbags reads no hash back from mcap
        assert r.typestore.fielddefs[c.msgtype] == ts.fielddefs[c.msgtype]
    assert np.array_equal(read_plan_bag(out)["p_px"], p.p_px)  # the custom message stays


def test_joint_trajectory_without_duration_is_timed_by_tau(tmp_path):
    sc = paper_replica()
    p = plan(sc.geometry(), "b", samples=11, margin=sc.margins)
    tr = read_trajectory_bag(write_plan_bag(p, tmp_path / "p.bag"))
    assert np.abs(tr["t"] - p.tau).max() < 1e-9
    assert np.array_equal(tr["velocities"].reshape(p.T, p.m, 3)[..., :2], p.p_dot_px)  # px per unit tau
    assert tr["accelerations"] is None  # derivatives=1: no accelerations, the field stays empty


# ---------------------------------------------------------------- the ibvsplan_msgs package


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_ros_package_message_matches_what_bags_embed(tmp_path, kind):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from ibvsplan.io.bags import open_bag

    text = MSG_FILE.read_text()
    types = get_types_from_msg(text, PLAN_MSGTYPE)
    assert types == get_types_from_msg(PLAN_MSG, PLAN_MSGTYPE)  # the shipped .msg is the writer's definition
    ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    ts.register(types)
    sc = paper_replica()
    out = write_plan_bag(plan(sc.geometry(), "cmin", samples=5, margin=sc.margins), _bag_path(tmp_path, kind),
                         kind=kind if kind != "mcap" else None)
    with open_bag(out) as r:
        c = next(c for c in r.connections if c.msgtype == PLAN_MSGTYPE)
        if kind == "ros1":
            assert c.digest == ts.generate_msgdef(PLAN_MSGTYPE)[1]  # the md5sum a catkin build of the package gives
        elif c.digest:  # sqlite3 stores the RIHS01 hash (a rosidl build of the package computes the same)
            assert c.digest == ts.hash_rihs01(PLAN_MSGTYPE)
        # the reader's types come from the definitions embedded in the bag
        assert r.typestore.fielddefs[PLAN_MSGTYPE] == ts.fielddefs[PLAN_MSGTYPE]
        assert "uint32 num_samples" in c.msgdef.data


def test_ros_package_files():
    pkg = MSG_FILE.parents[1]
    root = ET.parse(pkg / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "ibvsplan_msgs"
    deps = {e.text for e in root if e.tag.endswith("depend")}
    assert {"std_msgs", "catkin", "ament_cmake", "rosidl_default_generators", "message_generation"} <= deps
    cmake = (pkg / "CMakeLists.txt").read_text()
    assert "project(ibvsplan_msgs)" in cmake and "rosidl_generate_interfaces" in cmake
    assert "add_message_files(FILES ImagePointPlan.msg)" in cmake


# ---------------------------------------------------------------- CLI


def _cli(args):
    from ibvsplan.cli.main import cli

    return CliRunner().invoke(cli, args)


def test_cli_plan_writes_every_controller_output(tmp_path):
    sc = paper_replica()
    save_geometry(sc.geometry(), tmp_path / "g.yaml")
    r = _cli(["plan", "--geometry", str(tmp_path / "g.yaml"), "--margin", "100,100,100,50", "--duration", "5",
              "--normalized", "--camera-path", str(tmp_path / "cam.tum"), "--write-bag", str(tmp_path / "plan.bag"),
              "-n", "21", "-o", str(tmp_path / "plan.csv")])
    assert r.exit_code == 0, r.output
    head = (tmp_path / "plan.csv").read_text().splitlines()[0]
    assert head == "tau,t,point,id,u,v,Z,du_dt,dv_dt,dZ_dt,x,y,dx_dt,dy_dt"
    p = plan(sc.geometry(), "cmin", samples=21, margin="100,100,100,50", duration=5.0, derivatives=2)
    tr = read_trajectory_bag(tmp_path / "plan.bag")
    assert np.array_equal(tr["accelerations"].reshape(p.T, p.m, 3)[..., :2], p.p_ddot_px)
    stamps, t, q = read_camera_path(tmp_path / "cam.tum")
    C, q_ref = camera_poses(p, sc.K)
    assert np.abs(t - C).max() < 1e-8 and np.abs(q - q_ref).max() < 1e-8
    # same input -> same bytes, for every output
    again = _cli(["plan", "--geometry", str(tmp_path / "g.yaml"), "--margin", "100,100,100,50", "--duration", "5",
                  "--normalized", "--camera-path", str(tmp_path / "cam2.tum"), "-n", "21", "-o", str(tmp_path / "plan2.csv")])
    assert again.exit_code == 0
    assert (tmp_path / "plan.csv").read_bytes() == (tmp_path / "plan2.csv").read_bytes()
    assert (tmp_path / "cam.tum").read_bytes() == (tmp_path / "cam2.tum").read_bytes()


@pytest.mark.parametrize("option", [["--normalized"], ["--camera-path", "cam.tum"]])
def test_cli_refuses_outputs_that_need_K_without_K(tmp_path, option):
    g = dataclasses.replace(paper_replica().geometry(), camera=None)
    save_geometry(g, tmp_path / "g.yaml")
    opt = [o if o != "cam.tum" else str(tmp_path / o) for o in option]
    r = _cli(["plan", "--geometry", str(tmp_path / "g.yaml"), *opt, "-o", str(tmp_path / "p.csv")])
    assert r.exit_code == 3
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: plan[")  # one line, naming the input
    assert f"]: {option[0]} needs the camera intrinsics K" in lines[0]
    assert not (tmp_path / "p.csv").exists() and not (tmp_path / "cam.tum").exists()
    # a K that is only the estimation's coarse guess is no K either
    replica = paper_replica()
    g2 = dataclasses.replace(replica.geometry(), camera=Camera(replica.K, image_size=replica.image_size, source="coarse-guess"))
    save_geometry(g2, tmp_path / "g2.yaml")
    r = _cli(["plan", "--geometry", str(tmp_path / "g2.yaml"), *opt, "-o", str(tmp_path / "p.csv")])
    assert r.exit_code == 3 and "coarse guess" in r.output and not (tmp_path / "p.csv").exists()


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["franka_eye_in_hand.bag", "franka_eye_in_hand_db3"])
def test_batch_write_bag_carries_the_joint_trajectory_of_a_real_bag(shared_data, tmp_path, name):
    """Real eye-in-hand images (ROS1 and ROS2 bags): the copied bag's JointTrajectory is the written plan."""
    from ibvsplan import batch as B
    from ibvsplan.io.plan_file import read_plan

    bag = shared_data / "generated_bags" / name
    B.process_bag(str(bag), str(tmp_path), {"features": "chessboard:9x6", "topic": "/camera/image_raw"},
                  {"samples": 21, "duration": 5.0}, write_bag=True)
    csv_path, yaml_path, bag_out = B.outputs_for(str(bag), tmp_path, write_bag=True)
    p = read_plan(yaml_path)
    assert p.clock == "t" and p.has_rates
    tr = read_trajectory_bag(bag_out)
    pos = tr["positions"].reshape(p.T, p.m, 3)
    vel = tr["velocities"].reshape(p.T, p.m, 3)
    assert tr["joint_names"][0] == f"{p.ids[0]}/u"
    assert np.array_equal(pos[..., :2], p.p_px) and np.array_equal(vel[..., :2], p.p_dot_px)
    assert np.array_equal(vel[..., 2], p.Z_dot_rel)
    assert tr["accelerations"] is not None and np.all(np.isfinite(tr["accelerations"]))
    assert np.abs(tr["t"] - p.t_s).max() < 1e-9
    assert csv_path.read_text().splitlines()[0] == "tau,t,point,id,u,v,Z,du_dt,dv_dt,dZ_dt"
