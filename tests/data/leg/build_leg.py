"""Writes the files of the "leg" test model (run it with OpenSim 4.6 installed; the files it
writes are committed, this script says how they were made).

A planar leg: pelvis on a planar joint to ground (pelvis_tilt, pelvis_tx, pelvis_ty), hip,
knee and ankle pins, a patella whose angle a coupler constraint ties to the knee's, and toes
on a locked metatarsophalangeal pin. Eight muscles of four classes: the vasti insert at a
moving path point (a function of the knee angle), the hamstrings pass a conditional via
point (active while the knee is flexed past 0.5 rad), the rectus femoris inserts on the
patella, the gastrocnemius wraps a cylinder at the femoral condyles. A vertical ground
reaction force acts on the foot through ExternalLoads (data in leg_grf.mot); the actuators
file holds residuals (coordinate actuators on pelvis_tilt and pelvis_ty, a point actuator
pushing the pelvis along ground x) and reserves (coordinate actuators at hip, knee, ankle).
leg_motion.mot: 101 frames over 1 s of smooth sines, degrees for the rotations.
"""

from __future__ import annotations

import math
from pathlib import Path

import opensim as osim

HERE = Path(__file__).parent
T = [k / 100 for k in range(101)]


def motion(t: float) -> dict[str, float]:
    """The coordinates at time t: degrees for rotations, m for translations."""
    w = 2 * math.pi * t
    knee = -40.0 - 25.0 * math.sin(w + 1.0)
    return {"pelvis_tilt": 5.0 * math.sin(w), "pelvis_tx": 0.5 * t,
            "pelvis_ty": 0.95 + 0.02 * math.sin(2 * w), "hip_flexion": 10.0 + 20.0 * math.sin(w),
            "knee_angle": knee, "patella_angle": -0.5 * knee,
            "ankle_angle": 10.0 * math.sin(w), "mtp_angle": 0.0}


def body(model, name: str, mass: float, com: tuple[float, float, float], inertia: float):
    b = osim.Body(name, mass, osim.Vec3(*com), osim.Inertia(inertia))
    model.addBody(b)
    return b


def pin(model, name, parent, at_parent, child, coordinate, lo, hi):
    joint = osim.PinJoint(name, parent, osim.Vec3(*at_parent), osim.Vec3(0), child, osim.Vec3(0),
                          osim.Vec3(0))
    joint.upd_coordinates(0).setName(coordinate)
    joint.upd_coordinates(0).setRangeMin(lo)
    joint.upd_coordinates(0).setRangeMax(hi)
    model.addJoint(joint)
    return joint


def muscle(model, kind, name, f0, l0, ls, points):
    m = getattr(osim, kind)()
    m.setName(name)
    m.setMaxIsometricForce(f0)
    m.setOptimalFiberLength(l0)
    m.setTendonSlackLength(ls)
    m.setPennationAngleAtOptimalFiberLength(0.1)
    for k, (frame, at) in enumerate(points):
        m.addNewPathPoint(f"{name}-P{k + 1}", frame, osim.Vec3(*at))
    model.addForce(m)
    return m


def build() -> osim.Model:
    model = osim.Model()
    model.setName("leg")
    ground = model.getGround()
    pelvis = body(model, "pelvis", 10.0, (0, 0, 0), 0.1)
    femur = body(model, "femur", 7.0, (0, -0.2, 0), 0.1)
    patella = body(model, "patella", 0.05, (0, 0, 0), 1e-5)
    tibia = body(model, "tibia", 3.0, (0, -0.2, 0), 0.04)
    foot = body(model, "foot", 1.0, (0.05, -0.03, 0), 0.005)
    toes = body(model, "toes", 0.2, (0.02, 0, 0), 1e-4)

    planar = osim.PlanarJoint("ground_pelvis", ground, osim.Vec3(0), osim.Vec3(0), pelvis,
                              osim.Vec3(0), osim.Vec3(0))
    for i, (name, lo, hi) in enumerate((("pelvis_tilt", -1.0, 1.0), ("pelvis_tx", -5.0, 5.0),
                                        ("pelvis_ty", -1.0, 2.0))):
        planar.upd_coordinates(i).setName(name)
        planar.upd_coordinates(i).setRangeMin(lo)
        planar.upd_coordinates(i).setRangeMax(hi)
    model.addJoint(planar)
    pin(model, "hip", pelvis, (0, -0.1, 0), femur, "hip_flexion", -1.0, 2.0)
    pin(model, "knee", femur, (0, -0.4, 0), tibia, "knee_angle", -2.0, 0.1)
    pin(model, "patellofemoral", femur, (0.05, -0.38, 0), patella, "patella_angle", -0.1, 1.0)
    pin(model, "ankle", tibia, (0, -0.4, 0), foot, "ankle_angle", -0.8, 0.8)
    mtp = pin(model, "mtp", foot, (0.15, -0.04, 0), toes, "mtp_angle", -0.5, 0.5)
    mtp.upd_coordinates(0).setDefaultLocked(True)

    coupler = osim.CoordinateCouplerConstraint()
    coupler.setName("patella_follows_knee")
    independent = osim.ArrayStr()
    independent.append("knee_angle")
    coupler.setIndependentCoordinateNames(independent)
    coupler.setDependentCoordinateName("patella_angle")
    coupler.setFunction(osim.LinearFunction(-0.5, 0.0))
    model.addConstraint(coupler)

    muscle(model, "Thelen2003Muscle", "glut", 1500, 0.12, 0.045,
           [(pelvis, (-0.06, -0.04, 0)), (femur, (-0.03, -0.08, 0))])
    muscle(model, "Millard2012EquilibriumMuscle", "iliopsoas", 1200, 0.10, 0.14,
           [(pelvis, (0.05, 0.08, 0)), (femur, (0.03, -0.08, 0))])
    hams = muscle(model, "Thelen2003Muscle", "hamstrings", 2000, 0.10, 0.37,
                  [(pelvis, (-0.07, -0.08, 0)), (tibia, (-0.03, -0.06, 0))])
    via = osim.ConditionalPathPoint()
    via.setName("hamstrings-via")
    via.setParentFrame(femur)
    via.set_location(osim.Vec3(-0.05, -0.36, 0))
    via.setCoordinate(model.getCoordinateSet().get("knee_angle"))
    via.setRangeMin(-2.0)
    via.setRangeMax(-0.5)
    via.thisown = False  # the path point set owns it now
    hams.updGeometryPath().updPathPointSet().insert(1, via)
    vasti = muscle(model, "DeGrooteFregly2016Muscle", "vasti", 3000, 0.09, 0.16,
                   [(femur, (0.03, -0.2, 0))])
    moving = osim.MovingPathPoint()
    moving.setName("vasti-insertion")
    moving.setParentFrame(tibia)
    knee = model.getCoordinateSet().get("knee_angle")
    moving.set_x_location(osim.LinearFunction(0.015, 0.06))
    moving.set_y_location(osim.LinearFunction(0.01, -0.02))
    moving.set_z_location(osim.Constant(0.0))
    moving.setXCoordinate(knee)
    moving.setYCoordinate(knee)
    moving.setZCoordinate(knee)
    moving.thisown = False
    vasti.updGeometryPath().updPathPointSet().adoptAndAppend(moving)
    muscle(model, "Thelen2003Muscle", "rectus_femoris", 1000, 0.08, 0.33,
           [(pelvis, (0.04, -0.06, 0)), (patella, (0.02, 0.01, 0))])
    gastroc = muscle(model, "Millard2012EquilibriumMuscle", "gastrocnemius", 1500, 0.06, 0.34,
                     [(femur, (-0.02, -0.36, 0)), (foot, (-0.05, 0.02, 0))])
    condyles = osim.WrapCylinder()
    condyles.setName("condyles")
    condyles.set_radius(0.035)
    condyles.set_length(0.1)
    condyles.set_quadrant("-x")
    condyles.setFrame(femur)
    condyles.set_translation(osim.Vec3(0, -0.4, 0))
    condyles.thisown = False  # the femur owns it now
    femur.addWrapObject(condyles)
    gastroc.updGeometryPath().addPathWrap(condyles)
    muscle(model, "RigidTendonMuscle", "tibialis_anterior", 900, 0.09, 0.205,
           [(tibia, (0.03, -0.12, 0)), (foot, (0.08, 0.0, 0))])
    muscle(model, "DeGrooteFregly2016Muscle", "soleus", 3500, 0.05, 0.22,
           [(tibia, (-0.02, -0.12, 0)), (foot, (-0.05, 0.02, 0))])
    model.finalizeConnections()
    return model


def table(name: str, labels: list[str], rows: list[list[float]], in_degrees: bool) -> str:
    lines = [name, "version=1", f"nRows={len(rows)}", f"nColumns={len(labels) + 1}",
             f"inDegrees={'yes' if in_degrees else 'no'}", "endheader",
             "\t".join(["time", *labels])]
    lines += ["\t".join(repr(v) for v in [t, *row]) for t, row in zip(T, rows)]
    return "\n".join(lines) + "\n"


ACTUATORS = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
  <ForceSet name="leg_actuators">
    <objects>
      <CoordinateActuator name="residual_tilt">
        <coordinate>pelvis_tilt</coordinate>
        <optimal_force>100</optimal_force>
      </CoordinateActuator>
      <CoordinateActuator name="residual_ty">
        <coordinate>pelvis_ty</coordinate>
        <optimal_force>100</optimal_force>
      </CoordinateActuator>
      <PointActuator name="residual_fx">
        <body>pelvis</body>
        <point>0 0 0</point>
        <point_is_global>false</point_is_global>
        <direction>1 0 0</direction>
        <force_is_global>true</force_is_global>
        <optimal_force>100</optimal_force>
      </PointActuator>
{reserves}
    </objects>
  </ForceSet>
</OpenSimDocument>
"""
RESERVE = """      <CoordinateActuator name="reserve_{0}">
        <coordinate>{0}</coordinate>
        <optimal_force>10</optimal_force>
      </CoordinateActuator>"""

LOADS = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
  <ExternalLoads name="leg_loads">
    <objects>
      <ExternalForce name="ground_reaction">
        <applied_to_body>foot</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>grf_v</force_identifier>
        <point_identifier>grf_p</point_identifier>
        <data_source_name>leg_grf.mot</data_source_name>
      </ExternalForce>
    </objects>
    <datafile>leg_grf.mot</datafile>
  </ExternalLoads>
</OpenSimDocument>
"""


def main() -> None:
    osim.Logger.removeFileSink()
    model = build()
    model.printToXML(str(HERE / "leg.osim"))
    labels = list(motion(0.0))
    (HERE / "leg_motion.mot").write_text(
        table("leg_motion", labels, [[motion(t)[n] for n in labels] for t in T], True))
    grf = [[20.0 * math.sin(2 * math.pi * t), 150.0 + 80.0 * math.sin(2 * math.pi * t), 0.0,
            0.5 * t + 0.1, 0.0, 0.0] for t in T]
    (HERE / "leg_grf.mot").write_text(table("leg_grf", ["grf_vx", "grf_vy", "grf_vz", "grf_px",
                                                         "grf_py", "grf_pz"], grf, False))
    reserves = "\n".join(RESERVE.format(c) for c in ("hip_flexion", "knee_angle", "ankle_angle"))
    (HERE / "leg_actuators.xml").write_text(ACTUATORS.format(reserves=reserves))
    (HERE / "leg_external_loads.xml").write_text(LOADS)


if __name__ == "__main__":
    main()
