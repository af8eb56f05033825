//! Reader for LAMMPS/LIGGGHTS `write_data` files of atom style granular (`sphere` in LAMMPS).
//!
//! Accepted layout (the one `write_data` produces; see docs/scenes.md):
//!
//! ```text
//! title line (ignored)
//!
//! 144 atoms
//! 2 atom types
//!
//! 0.0 0.03 xlo xhi
//! 0.0 0.03 ylo yhi
//! 0.0 0.03 zlo zhi
//!
//! Atoms            (optionally "# granular" or "# sphere")
//!
//! id type diameter density x y z [ix iy iz]
//! ...
//!
//! Velocities       (optional)
//!
//! id vx vy vz wx wy wz
//! ```
//!
//! `#` starts a comment anywhere. Coefficient sections (`Masses`, `Pair Coeffs`, `PairIJ Coeffs`,
//! `* Coeffs`) are skipped; topology sections (`Bonds`, ...), triclinic boxes and other atom styles
//! are errors. Atoms come back sorted by id.

use std::path::Path;

/// One atom of the `Atoms` section, with its `Velocities` line if there was one.
#[derive(Clone, Debug, PartialEq)]
pub struct DataAtom {
    pub id: u64,
    /// 1-based atom type.
    pub atom_type: usize,
    pub diameter: f64,
    pub density: f64,
    /// Position as written (image flags are not applied).
    pub x: [f64; 3],
    pub image: Option<[i64; 3]>,
    pub v: [f64; 3],
    pub omega: [f64; 3],
    /// 1-based line of the Atoms entry.
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct DataFile {
    pub n_types: usize,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Sorted by id.
    pub atoms: Vec<DataAtom>,
    /// Whether a Velocities section was present.
    pub has_velocities: bool,
}

/// What went wrong, and on which 1-based line (None: the file as a whole).
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    pub line: Option<usize>,
    pub reason: String,
}

impl std::fmt::Display for DataError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "line {l}: {}", self.reason),
            None => f.write_str(&self.reason),
        }
    }
}

fn err<T>(line: usize, reason: impl Into<String>) -> Result<T, DataError> {
    Err(DataError { line: Some(line), reason: reason.into() })
}

/// Read (a regular file of at most `MAX_DATA_FILE_BYTES`) and parse a data file.
pub fn read(path: &Path) -> Result<DataFile, DataError> {
    let bytes = super::read::read_regular(path, super::read::MAX_DATA_FILE_BYTES, "data file")
        .map_err(|reason| DataError { line: None, reason })?;
    // Bytes that are not UTF-8 are tolerated where the parser ignores the text (the title line,
    // comments); anywhere else the replacement character fails to parse, naming the line.
    parse(&String::from_utf8_lossy(&bytes))
}

/// Split a line into its content and its comment (text after `#`).
fn split_comment(line: &str) -> (&str, &str) {
    match line.find('#') {
        Some(k) => (&line[..k], &line[k + 1..]),
        None => (line, ""),
    }
}

fn looks_numeric(token: &str) -> bool {
    token.chars().next().map(|c| c.is_ascii_digit() || c == '-' || c == '+' || c == '.').unwrap_or(false)
}

const COLUMN_NAMES: [&str; 10] = ["id", "type", "diameter", "density", "x", "y", "z", "ix", "iy", "iz"];
const VELOCITY_COLUMNS: [&str; 7] = ["id", "vx", "vy", "vz", "wx", "wy", "wz"];

fn parse_f64(tok: &str, line: usize, col: usize, name: &str) -> Result<f64, DataError> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => err(line, format!("column {col} ({name}) is '{tok}', not a finite number")),
        Err(_) => err(line, format!("column {col} ({name}) is '{tok}', not a number")),
    }
}

fn parse_int(tok: &str, line: usize, col: usize, name: &str) -> Result<i64, DataError> {
    tok.parse::<i64>().or_else(|_| err(line, format!("column {col} ({name}) is '{tok}', not an integer")))
}

fn parse_id(tok: &str, line: usize) -> Result<u64, DataError> {
    match tok.parse::<i64>() {
        Ok(v) if v > 0 => Ok(v as u64),
        Ok(v) => err(line, format!("column 1 (id) is {v}: atom ids must be positive")),
        Err(_) => err(line, format!("column 1 (id) is '{tok}', not an integer")),
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Section {
    Header,
    Atoms,
    Velocities,
    Skip,
}

/// Parse the text of a data file.
pub fn parse(text: &str) -> Result<DataFile, DataError> {
    let mut n_atoms: Option<(usize, usize)> = None; // (count, line)
    let mut n_types: Option<usize> = None;
    let mut bounds: [Option<(f64, f64)>; 3] = [None; 3];
    let mut atoms: Vec<DataAtom> = Vec::new();
    let mut atoms_section: Option<usize> = None;
    let mut velocities: Vec<(u64, [f64; 3], [f64; 3], usize)> = Vec::new();
    let mut velocities_section: Option<usize> = None;
    let mut section = Section::Header;

    for (k, raw) in text.lines().enumerate() {
        let ln = k + 1;
        if ln == 1 {
            continue; // the title line
        }
        let (content, comment) = split_comment(raw);
        let tokens: Vec<&str> = content.split_whitespace().collect();
        if tokens.is_empty() {
            continue;
        }
        if !looks_numeric(tokens[0]) {
            // A section keyword.
            let name = tokens.join(" ");
            section = match name.as_str() {
                "Atoms" => {
                    if atoms_section.is_some() {
                        return err(ln, "a second Atoms section");
                    }
                    let style = comment.trim();
                    if !style.is_empty() && style != "granular" && style != "sphere" {
                        return err(
                            ln,
                            format!("the Atoms section is for atom style '{style}'; only atom style granular (sphere) is supported"),
                        );
                    }
                    atoms_section = Some(ln);
                    Section::Atoms
                }
                "Velocities" => {
                    if velocities_section.is_some() {
                        return err(ln, "a second Velocities section");
                    }
                    velocities_section = Some(ln);
                    Section::Velocities
                }
                "Masses" => Section::Skip,
                s if s.ends_with(" Coeffs") => Section::Skip,
                "Bonds" | "Angles" | "Dihedrals" | "Impropers" | "Ellipsoids" | "Lines" | "Triangles" | "Bodies" => {
                    return err(ln, format!("section '{name}' is not supported (spheres only)"));
                }
                _ => return err(ln, format!("unknown section or header line '{}'", content.trim())),
            };
            continue;
        }
        match section {
            Section::Header => header_line(&tokens, ln, &mut n_atoms, &mut n_types, &mut bounds)?,
            Section::Skip => {}
            Section::Atoms => {
                if tokens.len() != 7 && tokens.len() != 10 {
                    return err(
                        ln,
                        format!(
                            "an Atoms line has {} columns, expected 7 (id type diameter density x y z) or 10 (with image flags ix iy iz)",
                            tokens.len()
                        ),
                    );
                }
                let id = parse_id(tokens[0], ln)?;
                let t = parse_int(tokens[1], ln, 2, COLUMN_NAMES[1])?;
                let diameter = parse_f64(tokens[2], ln, 3, COLUMN_NAMES[2])?;
                let density = parse_f64(tokens[3], ln, 4, COLUMN_NAMES[3])?;
                let mut x = [0.0; 3];
                for a in 0..3 {
                    x[a] = parse_f64(tokens[4 + a], ln, 5 + a, COLUMN_NAMES[4 + a])?;
                }
                let image = if tokens.len() == 10 {
                    let mut im = [0i64; 3];
                    for a in 0..3 {
                        im[a] = parse_int(tokens[7 + a], ln, 8 + a, COLUMN_NAMES[7 + a])?;
                    }
                    Some(im)
                } else {
                    None
                };
                if t < 1 {
                    return err(ln, format!("atom type {t}: atom types are numbered from 1"));
                }
                if let Some(nt) = n_types {
                    if t as usize > nt {
                        return err(ln, format!("atom type {t} exceeds the {nt} atom types of the header"));
                    }
                }
                if diameter <= 0.0 {
                    return err(ln, format!("diameter {diameter} must be > 0 (point particles are not supported)"));
                }
                if density <= 0.0 {
                    return err(ln, format!("density {density} must be > 0"));
                }
                atoms.push(DataAtom { id, atom_type: t as usize, diameter, density, x, image, v: [0.0; 3], omega: [0.0; 3], line: ln });
            }
            Section::Velocities => {
                if tokens.len() != 7 {
                    return err(ln, format!("a Velocities line has {} columns, expected 7 (id vx vy vz wx wy wz)", tokens.len()));
                }
                let id = parse_id(tokens[0], ln)?;
                let mut v = [0.0; 3];
                let mut w = [0.0; 3];
                for a in 0..3 {
                    v[a] = parse_f64(tokens[1 + a], ln, 2 + a, VELOCITY_COLUMNS[1 + a])?;
                    w[a] = parse_f64(tokens[4 + a], ln, 5 + a, VELOCITY_COLUMNS[4 + a])?;
                }
                velocities.push((id, v, w, ln));
            }
        }
    }

    let (n_atoms, n_atoms_line) = match n_atoms {
        Some(n) => n,
        None => return Err(DataError { line: None, reason: "the header has no 'N atoms' line".into() }),
    };
    let n_types = match n_types {
        Some(n) => n,
        None => return Err(DataError { line: None, reason: "the header has no 'M atom types' line".into() }),
    };
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for a in 0..3 {
        let name = ["xlo xhi", "ylo yhi", "zlo zhi"][a];
        match bounds[a] {
            Some((l, h)) => {
                lo[a] = l;
                hi[a] = h;
            }
            None => return Err(DataError { line: None, reason: format!("the header has no '{name}' line") }),
        }
    }
    if atoms.len() != n_atoms {
        let at = atoms_section.unwrap_or(n_atoms_line);
        return err(
            at,
            format!("the Atoms section has {} entries, but the header (line {n_atoms_line}) says {n_atoms} atoms", atoms.len()),
        );
    }
    atoms.sort_by_key(|a| a.id);
    for w in atoms.windows(2) {
        if w[0].id == w[1].id {
            let (a, b) = if w[0].line < w[1].line { (w[0].line, w[1].line) } else { (w[1].line, w[0].line) };
            return err(b, format!("atom id {} appears twice (also on line {a})", w[0].id));
        }
    }
    if let Some(vs) = velocities_section {
        if velocities.len() != n_atoms {
            return err(vs, format!("the Velocities section has {} entries, but there are {n_atoms} atoms", velocities.len()));
        }
        let mut seen = vec![0usize; atoms.len()];
        for (id, v, w, ln) in velocities {
            let k = match atoms.binary_search_by_key(&id, |a| a.id) {
                Ok(k) => k,
                Err(_) => return err(ln, format!("velocity for atom id {id}, which is not in the Atoms section")),
            };
            if seen[k] != 0 {
                return err(ln, format!("a second velocity for atom id {id} (also on line {})", seen[k]));
            }
            seen[k] = ln;
            atoms[k].v = v;
            atoms[k].omega = w;
        }
    }
    Ok(DataFile { n_types, lo, hi, atoms, has_velocities: velocities_section.is_some() })
}

fn header_line(
    tokens: &[&str],
    ln: usize,
    n_atoms: &mut Option<(usize, usize)>,
    n_types: &mut Option<usize>,
    bounds: &mut [Option<(f64, f64)>; 3],
) -> Result<(), DataError> {
    let words: Vec<&str> = tokens.iter().copied().skip_while(|t| looks_numeric(t)).collect();
    let numbers = &tokens[..tokens.len() - words.len()];
    let key = words.join(" ");
    let count = |what: &str| -> Result<usize, DataError> {
        if numbers.len() != 1 {
            return err(ln, format!("expected one number before '{what}'"));
        }
        numbers[0].parse::<usize>().or_else(|_| err(ln, format!("'{}' is not a count of {what}", numbers[0])))
    };
    match key.as_str() {
        "atoms" => {
            if let Some((_, first)) = *n_atoms {
                return err(ln, format!("a second 'atoms' line (the first is line {first})"));
            }
            let n = count("atoms")?;
            *n_atoms = Some((n, ln));
        }
        "atom types" => {
            if n_types.is_some() {
                return err(ln, "a second 'atom types' line");
            }
            let n = count("atom types")?;
            if n == 0 {
                return err(ln, "0 atom types");
            }
            *n_types = Some(n);
        }
        "xlo xhi" | "ylo yhi" | "zlo zhi" => {
            let a = ["xlo xhi", "ylo yhi", "zlo zhi"].iter().position(|s| *s == key).unwrap();
            if bounds[a].is_some() {
                return err(ln, format!("a second '{key}' line"));
            }
            if numbers.len() != 2 {
                return err(ln, format!("expected two numbers before '{key}'"));
            }
            let l = parse_f64(numbers[0], ln, 1, &key)?;
            let h = parse_f64(numbers[1], ln, 2, &key)?;
            if l >= h {
                return err(ln, format!("box {key}: {l} is not below {h}"));
            }
            bounds[a] = Some((l, h));
        }
        "xy xz yz" => return err(ln, "triclinic boxes (xy xz yz) are not supported"),
        "bonds"
        | "angles"
        | "dihedrals"
        | "impropers"
        | "bond types"
        | "angle types"
        | "dihedral types"
        | "improper types"
        | "ellipsoids"
        | "lines"
        | "triangles"
        | "bodies"
        | "extra bond per atom"
        | "extra angle per atom"
        | "extra dihedral per atom"
        | "extra improper per atom"
        | "extra special per atom" => {
            let n = count(&key)?;
            if n != 0 {
                return err(ln, format!("'{n} {key}': only plain spheres are supported"));
            }
        }
        "" => return err(ln, format!("a header line of numbers only: '{}'", tokens.join(" "))),
        _ => return err(ln, format!("unrecognised header line '{}'", tokens.join(" "))),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "LAMMPS data file via write_data, version Version LIGGGHTS-PUBLIC 3.8.0, timestep = 10

3 atoms
2 atom types

0.0000000000000000e+00 2.0000000000000000e-02 xlo xhi
0.0000000000000000e+00 2.0000000000000000e-02 ylo yhi
0.0000000000000000e+00 2.0000000000000000e-02 zlo zhi

Atoms # granular

3 1 4.0e-03 2.5e+03 1.5e-02 1.5e-02 1.5e-02 0 0 0
1 1 4.0e-03 2.5e+03 5.0e-03 5.0e-03 5.0e-03 0 0 0
2 2 3.0e-03 2.5e+03 1.2e-02 6.0e-03 7.0e-03 1 -1 0

Velocities

1 0.1 -0.2 0.3 0 0 0
2 0.1 -0.2 0.3 1 2 3
3 0.1 -0.2 0.3 0 0 0
";

    #[test]
    fn parses_and_sorts_by_id() {
        let d = parse(SAMPLE).unwrap();
        assert_eq!(d.n_types, 2);
        assert_eq!(d.hi, [0.02; 3]);
        assert_eq!(d.atoms.iter().map(|a| a.id).collect::<Vec<_>>(), vec![1, 2, 3]);
        let a2 = &d.atoms[1];
        assert_eq!(a2.atom_type, 2);
        assert_eq!(a2.diameter, 3.0e-3);
        assert_eq!(a2.x, [1.2e-2, 6.0e-3, 7.0e-3]);
        assert_eq!(a2.image, Some([1, -1, 0]));
        assert_eq!(a2.omega, [1.0, 2.0, 3.0]);
        assert_eq!(a2.line, 14);
        assert!(d.has_velocities);
    }

    #[test]
    fn seven_columns_and_no_velocities() {
        let t = "title\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nAtoms\n\n1 1 0.1 1000 0.5 0.5 0.5\n";
        let d = parse(t).unwrap();
        assert_eq!(d.atoms[0].image, None);
        assert_eq!(d.atoms[0].v, [0.0; 3]);
        assert!(!d.has_velocities);
    }

    fn error_of(t: &str) -> DataError {
        parse(t).unwrap_err()
    }

    #[test]
    fn repeated_header_lines_are_errors() {
        let t = "title\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nAtoms\n\n1 1 0.1 1000 0.5 0.5 0.5\n";
        for (from, to, line, what) in [
            ("1 atoms\n", "5 atoms\n1 atoms\n", 3, "a second 'atoms' line (the first is line 2)"),
            ("1 atom types\n", "1 atom types\n2 atom types\n", 4, "a second 'atom types' line"),
            ("0 1 ylo yhi\n", "0 1 ylo yhi\n0 2 ylo yhi\n", 6, "a second 'ylo yhi' line"),
        ] {
            let e = error_of(&t.replace(from, to));
            assert_eq!(e.line, Some(line), "{e}");
            assert!(e.reason.contains(what), "{e}");
        }
    }

    #[test]
    fn bytes_that_are_not_utf8_only_matter_where_they_are_read() {
        let dir = std::env::temp_dir().join(format!("dsm_utf8_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("latin1.data");
        let ok = b"LIGGGHTS data file, caf\xe9\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi # \xff\nAtoms\n\n1 1 0.1 1000 0.5 0.5 0.5\n";
        std::fs::write(&path, ok).unwrap();
        assert_eq!(read(&path).unwrap().atoms.len(), 1);
        let bad = b"title\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nAtoms\n\n1 1 0.1 1000 0.5 0.\xff5 0.5\n";
        std::fs::write(&path, bad).unwrap();
        let e = read(&path).unwrap_err();
        assert_eq!(e.line, Some(9), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn errors_name_the_line() {
        let bad = SAMPLE.replace("2 2 3.0e-03 2.5e+03 1.2e-02", "2 2 3.0e-03 abc 1.2e-02");
        let e = error_of(&bad);
        assert_eq!(e.line, Some(14));
        assert!(e.reason.contains("column 4 (density) is 'abc'"), "{e}");

        let bad = SAMPLE.replace("1 1 4.0e-03 2.5e+03 5.0e-03 5.0e-03 5.0e-03 0 0 0", "1 1 4.0e-03 2.5e+03 5.0e-03");
        let e = error_of(&bad);
        assert_eq!(e.line, Some(13));
        assert!(e.reason.contains("has 5 columns"), "{e}");

        let bad = SAMPLE.replace("3 1 4.0e-03", "2 1 4.0e-03");
        let e = error_of(&bad);
        assert_eq!(e.line, Some(14));
        assert!(e.reason.contains("atom id 2 appears twice (also on line 12)"), "{e}");

        let bad = SAMPLE.replace("2 2 3.0e-03", "2 3 3.0e-03");
        assert!(error_of(&bad).reason.contains("atom type 3 exceeds the 2 atom types"));

        let bad = SAMPLE.replace("3 atoms", "4 atoms");
        let e = error_of(&bad);
        assert_eq!(e.line, Some(10));
        assert!(e.reason.contains("has 3 entries, but the header (line 3) says 4 atoms"), "{e}");

        let bad = SAMPLE.replace("Atoms # granular", "Atoms # atomic");
        assert!(error_of(&bad).reason.contains("atom style 'atomic'"));

        let bad = SAMPLE.replace("2 0.1 -0.2 0.3 1 2 3", "7 0.1 -0.2 0.3 1 2 3");
        let e = error_of(&bad);
        assert_eq!(e.line, Some(19));
        assert!(e.reason.contains("atom id 7, which is not in the Atoms section"), "{e}");

        let bad = SAMPLE.replace("2 atom types\n", "2 atom types\n0.0 0.0 0.0 xy xz yz\n");
        assert!(error_of(&bad).reason.contains("triclinic"));

        let bad = SAMPLE.replace("0.0000000000000000e+00 2.0000000000000000e-02 ylo yhi\n", "");
        assert!(error_of(&bad).reason.contains("no 'ylo yhi' line"));

        let bad = SAMPLE.replace("1 1 4.0e-03", "1 1 -4.0e-03");
        assert!(error_of(&bad).reason.contains("diameter -0.004 must be > 0"));

        let bad = SAMPLE.replace("Velocities", "Bonds");
        assert!(error_of(&bad).reason.contains("section 'Bonds' is not supported"));
    }
}
