#!/usr/bin/env python3
"""Packages the shaker system example:

- target/shaker_system/ShakerDrive.fmu: the drive FMU (`cargo build --release -p shaker-drive-fmu`,
  the cdylib and drive-fmu/modelDescription.xml);
- target/shaker_system/ShakerSystem/: the SSP as a folder (SystemStructure.ssd, resources/ with both
  FMUs and the scene), which libcosim loads as it is, and the same zipped as
  target/shaker_system/ShakerSystem.ssp.

The bed FMU is target/fmu/DemStepMonitor.fmu (`make fmu`), built here if it is missing, or the one
given with --dem-fmu. Prints the paths it wrote."""

import argparse
import os
import platform
import shutil
import subprocess
import sys
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def target_dir():
    return os.environ.get("CARGO_TARGET_DIR") or os.path.join(ROOT, "target")


def zip_dir(folder, out):
    """Zips folder's files into out with sorted names (a reproducible archive)."""
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for base, dirs, files in os.walk(folder):
            dirs.sort()
            for f in sorted(files):
                path = os.path.join(base, f)
                z.write(path, os.path.relpath(path, folder))


def build_drive_fmu(out_dir, cargo=None):
    """Builds the drive's cdylib and packages it as out_dir/ShakerDrive.fmu; returns the path."""
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise SystemExit(f"build.py packages binaries/linux64 only; this is {sys.platform} {platform.machine()}")
    cargo = cargo or os.environ.get("CARGO", "cargo")
    # Shipped without debug information or build paths (the workspace's release profile keeps
    # line tables for profiling; this override applies to the drive's crate alone).
    strip = ["--config", "profile.release.package.shaker-drive-fmu.debug=false",
             "--config", "profile.release.package.shaker-drive-fmu.strip=true"]
    subprocess.run([cargo, "build", "--release", "-q", "-p", "shaker-drive-fmu"] + strip, cwd=ROOT, check=True)
    lib = os.path.join(target_dir(), "release", "libshaker_drive.so")
    stage = os.path.join(out_dir, "ShakerDrive")
    shutil.rmtree(stage, ignore_errors=True)
    os.makedirs(os.path.join(stage, "binaries", "linux64"))
    shutil.copy(os.path.join(HERE, "drive-fmu", "modelDescription.xml"), stage)
    shutil.copy(lib, os.path.join(stage, "binaries", "linux64", "ShakerDrive.so"))
    fmu = os.path.join(out_dir, "ShakerDrive.fmu")
    zip_dir(stage, fmu)
    shutil.rmtree(stage)
    return fmu


def build_dem_fmu(cargo=None):
    path = os.path.join(target_dir(), "fmu", "DemStepMonitor.fmu")
    cargo = cargo or os.environ.get("CARGO", "cargo")
    subprocess.run([cargo, "run", "-q", "-p", "xtask", "--", "fmu"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return path


def build_ssp(out_dir, drive_fmu, dem_fmu):
    """The SSP folder and the .ssp archive; returns (folder, archive)."""
    folder = os.path.join(out_dir, "ShakerSystem")
    shutil.rmtree(folder, ignore_errors=True)
    res = os.path.join(folder, "resources")
    os.makedirs(res)
    shutil.copy(os.path.join(HERE, "SystemStructure.ssd"), folder)
    shutil.copy(os.path.join(HERE, "shaker_bed.toml"), res)
    shutil.copy(drive_fmu, os.path.join(res, "ShakerDrive.fmu"))
    shutil.copy(dem_fmu, os.path.join(res, "DemStepMonitor.fmu"))
    archive = os.path.join(out_dir, "ShakerSystem.ssp")
    zip_dir(folder, archive)
    return folder, archive


def build(out_dir=None, dem_fmu=None):
    """Everything; returns dict(drive_fmu, dem_fmu, ssp_dir, ssp)."""
    out_dir = out_dir or os.path.join(target_dir(), "shaker_system")
    os.makedirs(out_dir, exist_ok=True)
    drive = build_drive_fmu(out_dir)
    dem = dem_fmu or build_dem_fmu()
    if not os.path.isfile(dem):
        raise SystemExit(f"the bed FMU {dem} does not exist (run `make fmu`)")
    folder, archive = build_ssp(out_dir, drive, dem)
    return dict(drive_fmu=drive, dem_fmu=dem, ssp_dir=folder, ssp=archive)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="output folder (default: target/shaker_system)")
    ap.add_argument("--dem-fmu", help="the bed FMU (default: target/fmu/DemStepMonitor.fmu, built by xtask)")
    a = ap.parse_args()
    for key, path in build(a.out, a.dem_fmu).items():
        print(f"{key}: {path}")


if __name__ == "__main__":
    main()
