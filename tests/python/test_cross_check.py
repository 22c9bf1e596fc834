"""FMI cross-check result sets (`feeder fmu cross-check`): each exported archive's folder
passes fmpy's cross-check validator (file sizes, modelDescription, `_ref.opt`, `_in.csv`,
`_ref.csv`), and fmpy as the importer reproduces `_ref.csv` from `_in.csv` within the
cross-check rules' tolerance band; its result folder (`_out.csv`, `passed`) passes the
result validator too."""

import os
import shutil
import subprocess

import fmpy
import numpy as np
import pytest
from fmpy.cross_check.validate_vendor_repo import (read_csv, validate_cross_check_result,
                                                   validate_test_fmu)
from fmpy.util import read_ref_opt_file

from conftest import ROOT


@pytest.fixture(scope="module")
def cc_root(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("cross-check")
    subprocess.run(["cargo", "run", "--release", "--quiet", "--", "fmu", "cross-check",
                    "--fmu-dir", str(fmu_dir), "--out", str(out)], cwd=ROOT, check=True)
    return out


def model_dirs(root):
    for dirpath, _, files in os.walk(root / "fmus"):
        if any(f.endswith(".fmu") for f in files):
            yield dirpath


def run_case(d, **start_values):
    """fmpy runs the archive of folder `d` on its `_in.csv` as `_ref.opt` says; returns
    (options, reference, result)."""
    name = os.path.basename(d)
    opt = read_ref_opt_file(os.path.join(d, f"{name}_ref.opt"))
    ref = read_csv(os.path.join(d, f"{name}_ref.csv"))
    inp = read_csv(os.path.join(d, f"{name}_in.csv"))
    res = fmpy.simulate_fmu(os.path.join(d, f"{name}.fmu"), start_time=opt["StartTime"],
                            stop_time=opt["StopTime"], step_size=opt["StepSize"],
                            output_interval=opt["OutputInterval"], input=inp,
                            start_values=start_values, output=list(ref.dtype.names[1:]))
    return opt, ref, res


def test_every_archive_has_a_valid_cross_check_folder(cc_root):
    dirs = list(model_dirs(cc_root))
    # FeederDrive, FeederLoadSurrogate and FeederLoadDEM, each in FMI 2.0 and 3.0
    assert len(dirs) == 6, dirs
    assert sum(os.path.basename(d) == "FeederLoadDEM" for d in dirs) == 2, dirs
    for d in dirs:
        problems = validate_test_fmu(d)
        assert problems == [], "\n".join(problems)
        assert os.path.isfile(os.path.join(d, "ReadMe.md"))


def test_fmpy_reproduces_the_reference(cc_root):
    import fmpy as f

    for d in model_dirs(cc_root):
        name = os.path.basename(d)
        opt, ref, res = run_case(d)
        # the importer's result folder, as the cross-check repository lays it out
        parts = d.split(os.sep)
        fmi_version, fmi_type, platform, tool, tool_version = parts[-6:-1]
        rdir = os.path.join(str(cc_root), "results", fmi_version, fmi_type, platform, "FMPy",
                            f.__version__, tool, tool_version, name)
        os.makedirs(rdir, exist_ok=True)
        names = ["time"] + list(ref.dtype.names[1:])
        np.savetxt(os.path.join(rdir, f"{name}_out.csv"),
                   np.column_stack([res[n] for n in names]), delimiter=",",
                   header=",".join(f'"{n}"' for n in names), comments="")
        from fmpy.cross_check import validate_result
        problem = validate_result(result=res, reference=ref, t_start=opt["StartTime"],
                                  t_stop=opt["StopTime"])
        assert problem is None, f"{d}: {problem}"
        open(os.path.join(rdir, "passed"), "w").close()
        problems = validate_cross_check_result(rdir)
        assert problems == [], "\n".join(problems)


def test_the_dem_reference_does_not_depend_on_the_thread_count(cc_root):
    """FeederLoadDEM's `_ref.csv` is computed with the scenario's worker threads (2); the DEM
    sums its forces in a fixed order, so the archive run by fmpy on one thread gives the same
    numbers to round-off — a much tighter check than the cross-check band."""
    d = next(d for d in model_dirs(cc_root)
             if os.path.basename(d) == "FeederLoadDEM" and os.sep + "2.0" + os.sep in d)
    _, ref, res = run_case(d, dem_threads=1)
    assert len(res) == len(ref)
    # the belt was driven: the case is not a fill at rest throughout
    assert ref["shear_force_n"][-1] > 1e3 and ref["gate_mass_flow_tph"][-1] > 100
    for n in ref.dtype.names[1:]:
        scale = max(np.abs(ref[n]).max(), 1e-12)
        dev = np.abs(res[n] - ref[n]).max() / scale
        assert dev < 1e-9, f"{n}: {dev:.2e} of its range apart on one thread"


def test_the_packaging_command_writes_the_sets_beside_the_archives(fmu_dir):
    """`feeder fmu build` ends with the cross-check sets of every archive it wrote, in the
    sibling folder `<out>-cross-check`, each accepted by fmpy's validator."""
    if os.environ.get("FEEDER_FMU_DIR"):
        pytest.skip("prebuilt archives: not written by this session's `feeder fmu build`")
    from pathlib import Path
    cc = Path(str(fmu_dir) + "-cross-check")
    dirs = sorted(model_dirs(cc))
    names = sorted(os.path.basename(d) for d in dirs)
    assert names == sorted(["FeederDrive", "FeederLoadSurrogate", "FeederLoadDEM"] * 2), names
    for d in dirs:
        assert validate_test_fmu(d) == [], d
