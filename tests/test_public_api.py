"""The package roots' public API (issue 17): the README's import line works, and importing a package
root is cheap and free of side effects (heavy modules load on first use only)."""

from __future__ import annotations

import subprocess
import sys

import pytest

MUST_SHOW = ("from certifier import Shape, certify, Certificate, verify_plan; "
             "from grasp_env import SensorlessGraspEnv; from agents import CertifiedExpert")


def _run(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return done.stdout.strip()


def test_must_show_import_line_works():
    out = _run(MUST_SHOW + "; print(certify.__module__, Certificate.__name__, SensorlessGraspEnv.__name__, "
                           "CertifiedExpert.__name__, callable(verify_plan), Shape.__name__)")
    assert out == "certifier.certify Certificate SensorlessGraspEnv CertifiedExpert True Shape"


def test_full_public_api():
    out = _run("from certifier import Shape, certify, CertifyOptions, Certificate, verify_plan, "
               "VerifierConfig; "
               "from grasp_env import SensorlessGraspEnv, EnvConfig; "
               "from agents import CertifiedExpert, expert_env, baselines; "
               "print(baselines.__name__, expert_env.__module__, VerifierConfig.__name__)")
    assert out == "agents.baselines agents.plan_library VerifierConfig"


@pytest.mark.parametrize("package", ["certifier", "agents"])
def test_package_root_imports_nothing_heavy(package):
    heavy = ("pyomo", "torch", "matplotlib", "pymunk", "shapely", "stable_baselines3")
    out = _run(f"import sys, {package}; print(sorted(m for m in {heavy!r} if m in sys.modules))")
    assert out == "[]"


def test_function_export_wins_over_its_submodule():
    """``certifier.certify`` is both a module and the function it defines: the export is the function,
    whether or not the module was imported first."""
    out = _run("import certifier.certify; from certifier import certify; import certifier; "
               "print(callable(certify), certifier.certify is certify, type(certify).__name__)")
    assert out == "True True function"


def test_unknown_name_is_an_attribute_error():
    import certifier

    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        certifier.nonexistent  # noqa: B018
