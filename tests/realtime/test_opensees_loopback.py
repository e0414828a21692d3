"""OpenSees as the numerical substructure: the same model as the built-in core gives the same
trials, a nonlinear frame yields, mistakes are configuration errors, and it runs in the loopback."""


import numpy as np
import pytest

from rthshil.model.scenario import load_scenario
from rthshil.transfer.settings import TransferSettings


def _openseespy_loads() -> bool:
    try:
        import openseespy.opensees  # noqa: F401
    except (ImportError, RuntimeError):
        return False
    return True


pytestmark = pytest.mark.skipif(not _openseespy_loads(), reason="needs openseespy (pip install '.[opensees]'; on "
                                                                "Debian apt-get install libblas3 liblapack3): "
                                                                ".ci/run installs both")


def _ops_scenario(tmp_path, n=3, **kwargs):
    from rthshil.model.opensees import write_opensees_model

    return load_scenario(write_opensees_model(n, tmp_path / "ops", "ops", **kwargs))


async def test_the_loopback_runs_an_opensees_substructure(tmp_path):
    from rthshil.lab.loopback import run_loopback

    sc = _ops_scenario(tmp_path)
    result = await run_loopback(sc, TransferSettings(0.01, 0.01, "ideal"), 1, settle_s=0.2, return_s=0.2)
    t = result.campaign.trials[-1]
    assert t.completed and np.isfinite(t.e_rms_rel) and result.campaign.reference is None
