"""OpenSees as the numerical substructure: the same model as the built-in core gives the same
trials, a nonlinear frame yields, mistakes are configuration errors, and it runs in the loopback."""


import numpy as np

from rthshil.transfer.settings import TransferSettings

from ..helpers.opensees import needs_openseespy, ops_scenario
from ..helpers.roomy import ROOMY_HEALTH

pytestmark = needs_openseespy


async def test_the_loopback_runs_an_opensees_substructure(tmp_path):
    from rthshil.lab.loopback import run_loopback

    sc = ops_scenario(tmp_path)
    result = await run_loopback(sc, TransferSettings(0.01, 0.01, "ideal"), 1, settle_s=0.2, return_s=0.2, health=ROOMY_HEALTH)
    t = result.campaign.trials[-1]
    assert t.completed and np.isfinite(t.e_rms_rel) and result.campaign.reference is None
