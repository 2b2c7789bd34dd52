"""factorwind import table: a CSV log and a map file → flight-log v1 (frames, units, quaternion order)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from factorwind.cli import main
from factorwind.errors import FlightLogError
from factorwind.flightlog import read_flight
from factorwind.importers.table import import_table, write_example_table

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE_MAP = ROOT / "docs" / "examples" / "table-map.toml"


@pytest.fixture(scope="module")
def original():
    spec = importlib.util.spec_from_file_location("table_example", ROOT / "scripts" / "table_example.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.example_flight(seed=43, duration=8.0)


def _at(series, values, t):
    return np.stack([np.interp(t, series.t, values[:, j]) for j in range(values.shape[1])], 1)


def test_example_map_round_trip_recovers_ned_frd_si(original, tmp_path, capsys):
    csv = write_example_table(original, tmp_path / "log.csv")
    out = tmp_path / "flight.mcap"
    assert main(["import", "table", str(csv), "--map", str(EXAMPLE_MAP), "-o", str(out),
                 "--vehicle", "tomic2016-hexa"]) == 0
    assert "table:" in capsys.readouterr().out
    f = read_flight(out, required=("/imu", "/pose", "/collective_thrust", "/external_wrench"))
    o = original
    t = f.pose.t_ns / 1e9 - o.t0_ns / 1e9
    assert len(f.pose) == len(o.pose)
    np.testing.assert_allclose(f.pose.position, o.pose.position, atol=1e-6)
    np.testing.assert_allclose(f.pose.velocity, o.pose.velocity, atol=1e-6)
    rel = Rotation.from_quat(f.pose.orientation, scalar_first=True).inv() * Rotation.from_quat(
        o.pose.orientation, scalar_first=True)
    assert np.max(rel.magnitude()) < 1e-6
    np.testing.assert_allclose(f.pose.angular_velocity, o.pose.angular_velocity, atol=1e-6)
    np.testing.assert_allclose(f.imu.accel, _at(o.imu, o.imu.accel, t), atol=1e-6)
    np.testing.assert_allclose(f.collective_thrust.thrust, _at(o.collective_thrust, o.collective_thrust.thrust, t),
                               atol=1e-6)
    np.testing.assert_allclose(f.external_wrench.force, _at(o.external_wrench, o.external_wrench.force, t),
                               atol=1e-6)
    assert f.collective_thrust.thrust[:, 2].max() < 0  # up in FRD
    # the imported flight runs: drag from the residual force, Σϖ from the collective thrust
    code = main(["estimate", str(out), "-o", str(tmp_path / "wind.mcap")])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "force: /external_wrench; Σϖ for the drag model from /collective_thrust" in err


def _map(tmp_path, text):
    path = tmp_path / "map.toml"
    path.write_text('format = "factorwind.table-map/1"\n[time]\ncolumn = "t"\n' + text)
    return path


def _csv(tmp_path, text):
    path = tmp_path / "log.csv"
    path.write_text(text)
    return path


POSE = '[pose]\nposition = ["x", "y", "z"]\nvelocity = ["vx", "vy", "vz"]\norientation = ["qw", "qx", "qy", "qz"]\n'
ROWS = "t,x,y,z,vx,vy,vz,qw,qx,qy,qz,ax,ay,az\n" + "".join(
    f"{0.01 * k},{k},0,0,1,2,3,1,0,0,0,{'' if k % 2 else '0'},{'' if k % 2 else '0'},{'' if k % 2 else '-9.8'}\n"
    for k in range(20))


def test_a_multi_rate_table_keeps_each_topic_at_its_rows(tmp_path):
    path = _map(tmp_path, POSE + '[imu]\naccel = ["ax", "ay", "az"]\ngyro = ["ax", "ay", "ax"]\n')
    report = import_table(_csv(tmp_path, ROWS), tmp_path / "f.mcap", path)
    f = read_flight(tmp_path / "f.mcap")
    assert len(f.pose) == 20 and len(f.imu) == 10
    assert "/imu: 10 of 20 rows carry a sample" in report.notes
    np.testing.assert_allclose(f.pose.velocity[0], [1, 2, 3])  # NED given, NED kept


def test_frames_units_and_quaternion_convention_are_applied(tmp_path):
    pose = POSE.replace('"qw", "qx", "qy", "qz"', '"qx", "qy", "qz", "qw"')
    text = '[frames]\nworld = "ENU"\nbody = "FLU"\n' + pose + 'quaternion = "xyzw"\nposition_unit = "cm"\n'
    rows = "t,x,y,z,vx,vy,vz,qx,qy,qz,qw\n0,100,200,300,1,2,3,0,0,0,1\n0.01,100,200,300,1,2,3,0,0,0,1\n"
    import_table(_csv(tmp_path, rows), tmp_path / "f.mcap", _map(tmp_path, text))
    f = read_flight(tmp_path / "f.mcap", required=("/pose",))
    np.testing.assert_allclose(f.pose.position[0], [2.0, 1.0, -3.0])  # ENU cm -> NED m
    np.testing.assert_allclose(f.pose.velocity[0], [2.0, 1.0, -3.0])
    # the identity (body FLU aligned with world ENU): forward points east, and body down is world down
    rot = Rotation.from_quat(f.pose.orientation[0], scalar_first=True)
    np.testing.assert_allclose(rot.apply([1.0, 0, 0]), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rot.apply([0, 0, 1.0]), [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("text, rows, message", [
    (POSE.replace("position", "posiiton", 1), ROWS, "'pose.posiiton': unknown field; did you mean 'position'?"),
    (POSE.replace('"vx"', '"v_x"'), ROWS, "column 'v_x' (map 'pose.velocity') not in the header; did you mean 'vx'?"),
    (POSE + 'position_unit = "feet"\n', ROWS, "'pose.position_unit': expected one of m, cm, mm, got 'feet'"),
    (POSE + '[rotorpy]\nx = 1\n', ROWS, "'rotorpy': unknown table"),
    (POSE, ROWS.replace("\n0.05,5,", "\n0.05,five,"), "row 7, column 'x': 'five' is not a number"),
    (POSE + 'quaternion = "zyxw"\n', ROWS, "'pose.quaternion': expected one of wxyz, xyzw"),
])
def test_bad_maps_and_tables_are_one_clear_error(tmp_path, text, rows, message):
    with pytest.raises(FlightLogError) as err:
        import_table(_csv(tmp_path, rows), tmp_path / "f.mcap", _map(tmp_path, text))
    assert message in str(err.value)
    assert not (tmp_path / "f.mcap").exists()


def test_table_needs_a_map(tmp_path, capsys):
    assert main(["import", "table", str(_csv(tmp_path, ROWS)), "-o", str(tmp_path / "f.mcap")]) == 2
    assert "--map MAP.toml is required" in capsys.readouterr().err
