//! `xtask merge A.fmu B.fmu ... -o OUT.fmu`: one FMU with the binaries of several, each built on
//! its own platform from the same sources. The FMUs must describe the same model: their
//! modelDescription.xml files must be identical byte for byte (the GUID inside them is what the
//! library checks at fmi2Instantiate). Every other file is taken once; a file that two FMUs both
//! carry must be the same in both (two different libraries for one platform folder, or different
//! documentation, mean different builds and are refused).

use std::collections::BTreeMap;
use std::fs;
use std::io::Read;
use std::path::Path;

/// The entries of an FMU: name -> (content, unix mode).
pub type Entries = BTreeMap<String, (Vec<u8>, u32)>;

pub fn read_fmu(path: &Path) -> Result<Entries, String> {
    let file = fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| format!("{}: not an FMU (zip archive): {e}", path.display()))?;
    let mut out = Entries::new();
    for k in 0..zip.len() {
        let mut f = zip.by_index(k).map_err(|e| format!("{}: entry {k}: {e}", path.display()))?;
        if f.is_dir() {
            continue;
        }
        let mut data = Vec::with_capacity(f.size() as usize);
        f.read_to_end(&mut data).map_err(|e| format!("{}: {}: {e}", path.display(), f.name()))?;
        let mode = f.unix_mode().map(|m| m & 0o777).unwrap_or(0o644);
        out.insert(f.name().to_string(), (data, mode));
    }
    Ok(out)
}

/// The first line at which two texts differ (1-based), with both lines, for the refusal message.
fn first_difference(a: &str, b: &str) -> (usize, String, String) {
    let (mut la, mut lb) = (a.lines(), b.lines());
    let mut n = 1;
    loop {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => n += 1,
            (x, y) => {
                let show = |s: Option<&str>| s.map(|s| s.trim().chars().take(160).collect()).unwrap_or_else(|| "<end of file>".into());
                return (n, show(x), show(y));
            }
        }
    }
}

/// The platform folders under binaries/ that an FMU has.
pub fn platforms(entries: &Entries) -> Vec<String> {
    let mut v: Vec<String> =
        entries.keys().filter_map(|n| n.strip_prefix("binaries/")).filter_map(|r| r.split_once('/').map(|(p, _)| p.to_string())).collect();
    v.dedup();
    v
}

/// Merge the FMUs at `inputs` (at least two) into one archive's entries, modelDescription.xml first.
pub fn merge_entries(inputs: &[(&Path, Entries)]) -> Result<Vec<(String, Vec<u8>, u32)>, String> {
    if inputs.len() < 2 {
        return Err("merge needs at least two FMUs".into());
    }
    let (first_path, first) = &inputs[0];
    let md =
        first.get("modelDescription.xml").ok_or_else(|| format!("{}: has no modelDescription.xml (not an FMU)", first_path.display()))?;
    let mut merged: BTreeMap<String, (Vec<u8>, u32, &Path)> = BTreeMap::new();
    for (path, entries) in inputs {
        let this =
            entries.get("modelDescription.xml").ok_or_else(|| format!("{}: has no modelDescription.xml (not an FMU)", path.display()))?;
        if this.0 != md.0 {
            let (line, a, b) = first_difference(&String::from_utf8_lossy(&md.0), &String::from_utf8_lossy(&this.0));
            return Err(format!(
                "{} and {} have different modelDescription.xml files (first difference at line {line}: `{a}` against `{b}`): \
                 they are not builds of the same model; build every platform from the same commit",
                first_path.display(),
                path.display()
            ));
        }
        if platforms(entries).is_empty() {
            return Err(format!("{}: has no binaries/<platform>/ folder", path.display()));
        }
        for (name, (data, mode)) in entries {
            match merged.get(name) {
                Some((d, _, from)) if d != data => {
                    return Err(format!(
                        "{} and {} both have {name} and the two differ: {}",
                        from.display(),
                        path.display(),
                        if name.starts_with("binaries/") {
                            "two different libraries for one platform; keep one of the FMUs for that platform"
                        } else {
                            "the FMUs were packaged from different sources"
                        }
                    ));
                }
                Some(_) => {}
                None => {
                    merged.insert(name.clone(), (data.clone(), *mode, path));
                }
            }
        }
    }
    let mut out = Vec::with_capacity(merged.len());
    if let Some((d, m, _)) = merged.remove("modelDescription.xml") {
        out.push(("modelDescription.xml".to_string(), d, m));
    }
    out.extend(merged.into_iter().map(|(n, (d, m, _))| (n, d, m)));
    Ok(out)
}

/// Read the FMUs, merge them and write `out`. Returns the platform folders of the result.
pub fn merge_fmus(inputs: &[&Path], out: &Path) -> Result<Vec<String>, String> {
    let read: Vec<(&Path, Entries)> = inputs.iter().map(|p| read_fmu(p).map(|e| (*p, e))).collect::<Result<_, _>>()?;
    let entries = merge_entries(&read)?;
    crate::write_fmu(&entries, out)?;
    let as_map: Entries = entries.into_iter().map(|(n, d, m)| (n, (d, m))).collect();
    Ok(platforms(&as_map))
}
