//! A blendshape corpus's own vocabulary (FORMAT.md `units = "weight"`,
//! and the talkface extension `[blendshapes]` in `corpus.toml`): what the
//! manifest says about which morph target a channel drives. The map of the
//! channels onto a mesh's targets, and the posing, are
//! [`crate::animate::blendshapes`]'s.

/// A `[blendshapes]` entry that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("[blendshapes]: {0}")]
pub struct OverrideError(pub String);

/// True for the units of a blendshape corpus (FORMAT.md: `units = "weight"`).
pub fn is_weight_units(units: &str) -> bool {
    units.eq_ignore_ascii_case("weight") || units.eq_ignore_ascii_case("weights")
}

/// One entry of a corpus's `[blendshapes]` table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Override {
    /// The target (an ARKit name, or any target name of the mesh); `None`: drives nothing.
    pub target: Option<String>,
    pub factor: f32,
}

impl Override {
    /// Parses `"name"`, `""` (nothing) or `{ target = "name", factor = F }`.
    pub fn from_toml(channel: &str, v: &toml::Value) -> Result<Override, OverrideError> {
        let target = |s: &str| if s.trim().is_empty() { None } else { Some(s.trim().to_string()) };
        match v {
            toml::Value::String(s) => Ok(Override { target: target(s), factor: 1.0 }),
            toml::Value::Table(t) => {
                if let Some(k) = t.keys().find(|k| *k != "target" && *k != "factor") {
                    return Err(OverrideError(format!("{channel}: unknown key `{k}` (keys: target, factor)")));
                }
                let name = t.get("target").and_then(|x| x.as_str()).ok_or_else(|| {
                    OverrideError(format!("{channel}: `target` must be given as a string"))
                })?;
                let factor = match t.get("factor") {
                    None => 1.0,
                    Some(toml::Value::Float(f)) => *f,
                    Some(toml::Value::Integer(i)) => *i as f64,
                    Some(other) => return Err(OverrideError(format!("{channel}: factor `{other}` is not a number"))),
                };
                if !(factor.is_finite() && factor.abs() <= 100.0) {
                    return Err(OverrideError(format!("{channel}: factor {factor:e} must be finite, within ±100")));
                }
                Ok(Override { target: target(name), factor: factor as f32 })
            }
            other => Err(OverrideError(format!(
                "{channel} = {other}: expected a target name, \"\" or {{ target = \"…\", factor = … }}"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn override_entries_parse() {
        let t: toml::Table = toml::from_str("a = \"jawOpen\"\nb = \"\"\nc = { target = \"mouthFunnel\", factor = 0.5 }\nd = 3\ne = { target = \"x\", factor = inf }\nf = { target = \"x\", gain = 1 }").unwrap();
        assert_eq!(Override::from_toml("a", &t["a"]).unwrap(), Override { target: Some("jawOpen".into()), factor: 1.0 });
        assert_eq!(Override::from_toml("b", &t["b"]).unwrap().target, None);
        assert_eq!(Override::from_toml("c", &t["c"]).unwrap().factor, 0.5);
        for k in ["d", "e", "f"] {
            assert!(Override::from_toml(k, &t[k]).is_err(), "{k}");
        }
    }
}
