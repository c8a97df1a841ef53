"""The FMU in OSP libcosim (libcosimpy 0.0.6): an execution with a 10 ms step in which a
simple motion source (an override manipulator that writes the sway kinematics each step)
drives the tank; the probe pressures equal a manual fmpy FMU2Slave run of the same motion."""

import numpy as np
from fmpy import read_model_description
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from test_fmu import H, INPUTS, L0, OUTPUTS, Slave, kinematics, unzipdir  # noqa: F401 (fixture)

STEPS = 40


def test_osp_execution_gives_the_same_pressures(fmu_path, unzipdir):
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    tank = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path), instance_name="tank"))
    source = CosimManipulator.create_override()
    ex.add_manipulator(manipulator=source)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer=observer)
    assert ex.real_initial_value(tank, vr["l0"], L0)
    rows = []
    for k in range(STEPS):
        # The motion source: kinematics at the start of the coming step.
        assert source.slave_real_values(tank, [vr[n] for n in INPUTS], kinematics(round(k * H, 12)))
        assert ex.step()
        rows.append(observer.last_real_values(tank, [vr[n] for n in OUTPUTS]))
    ex.stop()
    osp = np.array(rows)

    ref = Slave(fmu_path, unzipdir, "reference")
    expected = ref.run(STEPS)
    ref.close()
    # OSP computes its time points in integer nanoseconds; the FMU tolerates the round-off.
    np.testing.assert_allclose(osp, expected, rtol=1e-9, atol=1e-6)
    assert np.abs(osp[:, 0]).max() > 10.0, "the probe sees water"
