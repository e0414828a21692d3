"""An OpenSees shear building as a scenario, for the tests that need openseespy (the opensees extra)."""

import pytest

from rthshil.model.scenario import load_scenario


def openseespy_loads() -> bool:
    try:
        import openseespy.opensees  # noqa: F401
    except (ImportError, RuntimeError):
        return False
    return True


needs_openseespy = pytest.mark.skipif(not openseespy_loads(), reason="needs openseespy (pip install '.[opensees]'; on "
                                                                "Debian apt-get install libblas3 liblapack3): "
                                                                ".ci/run installs both")


def ops_scenario(tmp_path, n=3, **kwargs):
    from rthshil.model.opensees import write_opensees_model

    return load_scenario(write_opensees_model(n, tmp_path / "ops", "ops", **kwargs))
