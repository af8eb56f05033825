//! The scene file as written (TOML, deserialized with serde): every key of docs/scenes.md, unknown
//! keys rejected. Nothing here is validated beyond its type; `validate` turns it into a `Scene`.

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub gravity: Option<[f64; 3]>,
    pub domain: Option<DomainFile>,
    pub contact: Option<ContactFile>,
    #[serde(default)]
    pub material: Vec<MaterialFile>,
    pub pair: Option<PairFile>,
    #[serde(default)]
    pub wall: Vec<WallFile>,
    #[serde(default)]
    pub mesh: Vec<MeshFile>,
    #[serde(default)]
    pub particles: Vec<ParticlesFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TranslateFile {
    pub velocity: Option<[f64; 3]>,
    pub direction: Option<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotateFile {
    pub point: [f64; 3],
    pub axis: [f64; 3],
    pub omega: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscillateFile {
    pub direction: [f64; 3],
    pub amplitude: f64,
    pub frequency: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshFile {
    pub file: String,
    pub scale: Option<f64>,
    pub offset: Option<[f64; 3]>,
    /// 1-based, as for walls.
    pub material: Option<i64>,
    pub closed: Option<bool>,
    pub driven: Option<bool>,
    pub translate: Option<TranslateFile>,
    pub rotate: Option<RotateFile>,
    pub oscillate: Option<OscillateFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainFile {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub periodic: Option<[bool; 3]>,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalFile {
    Hertz,
    Hooke,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub enum TangentialFile {
    #[serde(rename = "history")]
    History,
    #[serde(rename = "none")]
    Off,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactFile {
    pub normal: Option<NormalFile>,
    pub tangential: Option<TangentialFile>,
    pub limit_force: Option<bool>,
    pub characteristic_velocity: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    pub density: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairFile {
    pub restitution: Option<Vec<Vec<f64>>>,
    pub friction: Option<Vec<Vec<f64>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveFile {
    pub amplitude: f64,
    pub frequency: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallFile {
    pub point: [f64; 3],
    pub normal: [f64; 3],
    /// 1-based; signed so that 0 and negative numbers get our own message.
    pub material: Option<i64>,
    pub driven: Option<bool>,
    pub drive: Option<DriveFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxFile {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

/// `{ mean = [..], sigma = .. }`: Gaussian per component. Only a table: serde would also take an
/// array for a struct (its fields by position), and `velocity = [0.0, 0.0, -0.2]` would then fail
/// with "expected an array of length 3" on the first number, which points the wrong way.
#[derive(Debug)]
pub struct GaussianFile {
    pub mean: Option<[f64; 3]>,
    pub sigma: Option<f64>,
}

impl<'de> Deserialize<'de> for GaussianFile {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Table {
            mean: Option<[f64; 3]>,
            sigma: Option<f64>,
        }
        struct OnlyTable;
        impl<'de> Visitor<'de> for OnlyTable {
            type Value = GaussianFile;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a table { mean = [x, y, z], sigma = s } (for one value for every particle: { mean = [x, y, z] })")
            }
            fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<GaussianFile, A::Error> {
                let t = Table::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(GaussianFile { mean: t.mean, sigma: t.sigma })
            }
        }
        d.deserialize_map(OnlyTable)
    }
}

/// `radius = 0.002` or `radius = [0.0019, 0.0021]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RadiusFile {
    One(f64),
    Range(f64, f64),
}

impl<'de> Deserialize<'de> for RadiusFile {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RadiusFile;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a radius in m: a number, or [min, max] for a uniform range")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RadiusFile, E> {
                Ok(RadiusFile::One(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RadiusFile, E> {
                Ok(RadiusFile::One(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RadiusFile, E> {
                Ok(RadiusFile::One(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RadiusFile, A::Error> {
                let mut v: Vec<f64> = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                if v.len() != 2 {
                    return Err(de::Error::invalid_length(v.len(), &"[min, max] (2 numbers)"));
                }
                Ok(RadiusFile::Range(v[0], v[1]))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesFile {
    // Generated.
    pub count: Option<u64>,
    pub radius: Option<RadiusFile>,
    pub material: Option<i64>,
    pub region: Option<BoxFile>,
    pub velocity: Option<GaussianFile>,
    pub omega: Option<GaussianFile>,
    pub seed: Option<u64>,
    // One particle at a given position.
    pub position: Option<[f64; 3]>,
    // Read from a write_data file.
    pub data: Option<String>,
}
