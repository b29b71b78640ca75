"""A kernel module's name covers the source of the model's modules and of every module they
import within their package, transitively (``hevdp.dp.codegen.model_sources``): a helper the
kernel inlines from another module cannot change without a fresh kernel."""

from __future__ import annotations

import sys

import toymodels as toy

from hevdp.dp import codegen


def _package(tmp_path, monkeypatch):
    """A package ``kpkg``: ``model`` imports ``helper``, which imports ``deep``; ``unrelated``
    is imported by none of them."""
    pkg = tmp_path / "kpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "model.py").write_text("from .helper import scale\n\n\ndef cost(x):\n    return scale(x)\n")
    (pkg / "helper.py").write_text("from kpkg.deep import FACTOR\n\n\ndef scale(x):\n    return FACTOR * x\n")
    (pkg / "deep.py").write_text("FACTOR = 2.0\n")
    (pkg / "unrelated.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for m in [m for m in sys.modules if m == "kpkg" or m.startswith("kpkg.")]:
        monkeypatch.delitem(sys.modules, m)
    names = tuple((ph, name) for ph, _, name in toy.MODEL.functions(False).names)
    return pkg, codegen.ModelFunctions("kpkg.model", names)


def test_editing_an_imported_helper_module_changes_the_kernel_name(tmp_path, monkeypatch):
    pkg, fns = _package(tmp_path, monkeypatch)
    assert set(codegen.model_sources(fns.modules())) == {"kpkg.model", "kpkg.helper", "kpkg.deep"}
    before = codegen.kernel_name("template_onestate", fns)
    (pkg / "unrelated.py").write_text("X = 2  # not imported by the model\n")
    assert codegen.kernel_name("template_onestate", fns) == before
    (pkg / "deep.py").write_text("FACTOR = 3.0\n")   # two imports away, a constant a kernel would freeze
    after = codegen.kernel_name("template_onestate", fns)
    assert after != before
    (pkg / "helper.py").write_text("from kpkg.deep import FACTOR\n\n\ndef scale(x):\n    return FACTOR * x * 1.0\n")
    assert codegen.kernel_name("template_onestate", fns) not in (before, after)


def test_the_buses_kernels_cover_the_shared_ocv_helper():
    for model in ("hevdp.vehicles.series.dp_model", "hevdp.vehicles.parallel.dp_model"):
        assert "hevdp.vehicles.ocv_table" in codegen.model_sources([model])


def test_the_kernel_name_is_the_name_load_kernels_imports():
    fns = toy.MODEL.functions(False)
    assert codegen.load_kernels("template_onestate", fns).__name__ == codegen.kernel_name("template_onestate", fns)
