"""The FMU as shipped: its x86_64 Linux library needs glibc 2.17 at most, carries no debug
information and no build paths, and gives the same bits as a library linked against this machine's
glibc; packaging puts each platform into its FMI folder, and `xtask merge` combines FMUs of several
platforms only when their modelDescription.xml files are identical."""

import io
import os
import re
import subprocess
import zipfile

import numpy as np
import pytest
from elftools.elf.elffile import ELFFile
from elftools.elf.gnuversions import GNUVerNeedSection
from fmpy import simulate_fmu
from fmpy.util import fmu_info

from conftest import ROOT, Log

LIBRARY = "binaries/linux64/DemStepMonitor.so"
CARGO = os.environ.get("CARGO", "cargo")


def xtask(*args):
    """`cargo run -p xtask -- ARGS`: (exit code, stdout + stderr)."""
    r = subprocess.run([CARGO, "run", "-q", "-p", "xtask", "--", *args], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return r.returncode, r.stdout


def entries(fmu):
    with zipfile.ZipFile(fmu) as z:
        return {i.filename: z.read(i.filename) for i in z.infolist()}


def write_fmu(path, files):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)


def elf(data):
    return ELFFile(io.BytesIO(data))


def required_glibc(data):
    """The GLIBC_x.y[.z] versions the library's version-needs section asks for."""
    versions = set()
    for section in elf(data).iter_sections():
        if isinstance(section, GNUVerNeedSection):
            for _, auxiliaries in section.iter_versions():
                for aux in auxiliaries:
                    m = re.fullmatch(r"GLIBC_(\d+(?:\.\d+)+)", aux.name)
                    if m:
                        versions.add(tuple(int(x) for x in m.group(1).split(".")))
    return versions


@pytest.fixture(scope="session")
def library(fmu_path):
    files = entries(fmu_path)
    assert LIBRARY in files, sorted(files)
    return files[LIBRARY]


def test_library_needs_glibc_2_17_at_most(library):
    versions = required_glibc(library)
    # A library that asked for no glibc version at all would mean the section was not read.
    assert (2, 2, 5) in versions, versions
    newest = max(versions)
    assert newest <= (2, 17), f"the library requires GLIBC_{'.'.join(map(str, newest))}, above 2.17: {sorted(versions)}"


def test_library_has_no_debug_information_and_no_build_paths(library, fmu_path):
    names = [s.name for s in elf(library).iter_sections()]
    debug = [n for n in names if n.startswith((".debug", ".zdebug"))]
    assert not debug, f"debug sections in the shipped library: {debug}"
    assert ".symtab" not in names, "the shipped library has a full symbol table (not stripped)"
    cargo_home = os.environ.get("CARGO_HOME") or os.path.expanduser("~/.cargo")
    for path in {ROOT, os.path.realpath(ROOT), cargo_home, os.path.expanduser("~")}:
        assert path.encode() not in library, f"the shipped library contains the path {path}"
    assert b"/registry/src/" not in library
    # The panic locations are still there, relative.
    assert b"src/fmi2/" in library
    size = os.path.getsize(fmu_path)
    assert size <= 2 * 1024 * 1024, f"the FMU is {size} bytes, more than 2 MB"


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    """The FMU with a library built by plain cargo, linked against this machine's glibc.

    `make test` passes the cdylib that `cargo test` just built (DSM_NATIVE_LIBRARY: the same source,
    plain cargo, the test profile), which saves a second release build; without it the native
    release library is built here."""
    out = tmp_path_factory.mktemp("native") / "DemStepMonitor.fmu"
    lib = os.environ.get("DSM_NATIVE_LIBRARY")
    if lib:
        assert os.path.isfile(lib), f"DSM_NATIVE_LIBRARY = {lib} does not exist"
        code, text = xtask("package", lib, "--out", str(out))
    else:
        code, text = xtask("fmu", "--native", "--out", str(out))
    assert code == 0, text
    return str(out)


def test_native_build_needs_this_machines_glibc(native_fmu, library):
    # The comparison below means something only if the two libraries were linked differently.
    native = entries(native_fmu)[LIBRARY]
    assert native != library
    assert required_glibc(native) != required_glibc(library)


@pytest.mark.parametrize("scene, stop, start", [
    ("impact", 0.02, {}),
    ("gas", 0.005, {"dt": 2e-5}),
    ("shaker", 0.004, {"wall_velocity": 0.05}),
])
def test_portable_library_gives_the_same_bits_as_the_native_build(fmu_path, native_fmu, scene, stop, start):
    md_outputs = None
    results = []
    for fmu in (fmu_path, native_fmu):
        log = Log()
        res = simulate_fmu(fmu, start_values={"scene": scene, **start}, stop_time=stop, output_interval=1e-3,
                           logger=log)
        md_outputs = [n for n in res.dtype.names if n != "time"]
        results.append(res)
    a, b = results
    assert len(a) == len(b) > 2
    assert a["n_steps"][-1] > 0
    for name in ["time"] + md_outputs:
        x, y = np.ascontiguousarray(a[name]), np.ascontiguousarray(b[name])
        assert x.tobytes() == y.tobytes(), f"{scene}: {name} differs: {x[x != y][:3]} vs {y[x != y][:3]}"


def test_packaging_puts_aarch64_linux_into_its_platform_tuple_folder(tmp_path, library):
    lib = tmp_path / "libdem_step_monitor.so"
    lib.write_bytes(library)
    out = tmp_path / "aarch64.fmu"
    code, text = xtask("package", str(lib), "--target", "aarch64-unknown-linux-gnu", "--out", str(out))
    assert code == 0, text
    names = set(entries(out))
    assert "binaries/aarch64-linux/DemStepMonitor.so" in names and not any(n.startswith("binaries/linux64") for n in names)
    code, text = xtask("package", str(lib), "--target", "riscv64gc-unknown-linux-gnu", "--out", str(tmp_path / "x.fmu"))
    assert code != 0 and "no FMI platform folder for target riscv64gc-unknown-linux-gnu" in text, text
    assert not (tmp_path / "x.fmu").exists()


def as_windows(files):
    """The FMU as a win64 build would package it: the library in binaries/win64 (its bytes are
    changed so the two libraries differ, as two platforms' builds do)."""
    out = {n: d for n, d in files.items() if not n.startswith("binaries/")}
    out["binaries/win64/DemStepMonitor.dll"] = b"MZ" + files[LIBRARY][2:]
    return out


def test_merge_combines_the_platforms_of_two_fmus(fmu_path, tmp_path):
    files = entries(fmu_path)
    win = tmp_path / "win64.fmu"
    write_fmu(win, as_windows(files))
    out = tmp_path / "merged.fmu"
    code, text = xtask("merge", fmu_path, str(win), "-o", str(out))
    assert code == 0, text
    assert "platforms: linux64, win64" in text, text
    merged = entries(out)
    assert merged[LIBRARY] == files[LIBRARY]
    assert merged["binaries/win64/DemStepMonitor.dll"][:2] == b"MZ"
    assert merged["modelDescription.xml"] == files["modelDescription.xml"]
    assert set(merged) == set(files) | {"binaries/win64/DemStepMonitor.dll"}
    assert "Platforms          linux64, win64" in fmu_info(str(out))
    # The merged FMU runs here, on its linux64 library, with the original's results.
    runs = [simulate_fmu(f, start_values={"scene": "impact"}, stop_time=0.005, logger=Log()) for f in (fmu_path, str(out))]
    assert runs[0].tobytes() == runs[1].tobytes()


def test_merge_refuses_fmus_whose_model_descriptions_differ(fmu_path, tmp_path):
    files = as_windows(entries(fmu_path))
    xml = files["modelDescription.xml"].decode()
    assert ' description="' in xml
    files["modelDescription.xml"] = xml.replace(' description="', ' description="Another model: ', 1).encode()
    other = tmp_path / "other.fmu"
    write_fmu(other, files)
    out = tmp_path / "merged.fmu"
    code, text = xtask("merge", fmu_path, str(other), "-o", str(out))
    assert code != 0
    assert "have different modelDescription.xml files" in text and str(other) in text and "line " in text, text
    assert not out.exists()


def test_merge_refuses_two_different_libraries_for_one_platform(fmu_path, tmp_path):
    files = entries(fmu_path)
    files[LIBRARY] = files[LIBRARY][:-1] + bytes([files[LIBRARY][-1] ^ 0xFF])
    other = tmp_path / "other.fmu"
    write_fmu(other, files)
    code, text = xtask("merge", fmu_path, str(other), "-o", str(tmp_path / "merged.fmu"))
    assert code != 0 and f"both have {LIBRARY} and the two differ" in text, text
