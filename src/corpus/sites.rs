//! Anatomical marker sites and the names EMA and face-mocap corpora give
//! their sensors.
//!
//! A corpus marker is tied to a face by its **site** ([`Site`]): where on
//! the speaker it was glued. The site comes from, in this order:
//!
//! 1. the marker's exact name in the mesh's landmarks file (`upper_lip_center`,
//!    `chin_lower`, ...: the names the synthetic corpus uses);
//! 2. the corpus's `[markers]` table (`ML = "lip_corner_left"`, FORMAT.md v1.1);
//! 3. an `aliases` list on a `[[marker]]` or `[[landmark]]` of the landmarks file;
//! 4. the alias table below ([`alias`]), matched without regard to case.
//!
//! | names (any case) | site | kind |
//! |---|---|---|
//! | `UL`, `ULC`, `ULIP_C`, `UPPER_LIP` | `upper_lip` | skin |
//! | `LL`, `LLC`, `LLIP_C`, `LOWER_LIP` | `lower_lip` | skin |
//! | `LC_L`, `LCL`, `ML`, `LLIP`, `LMC`, `LIP_L`, `MOUTH_L` | `lip_corner_left` | skin |
//! | `LC_R`, `LCR`, `MR`, `RLIP`, `RMC`, `LIP_R`, `MOUTH_R` | `lip_corner_right` | skin |
//! | `JAW`, `CHIN`, `MENTON`, `MNT` | `chin` | skin (the mandible) |
//! | `JAWL`, `JAW_L`, `LJAW` | `jaw_left` | skin (the mandible) |
//! | `JAWR`, `JAW_R`, `RJAW` | `jaw_right` | skin (the mandible) |
//! | `CHEEK_L`, `LCHEEK` / `CHEEK_R`, `RCHEEK` | `cheek_left` / `cheek_right` | skin |
//! | `NOSE`, `NT` | `nose` | head reference |
//! | `FH`, `FOREHEAD` | `forehead` | head reference |
//! | `REF`, `NAS`, `NASION`, `LMA`, `RMA`, `HEAD`, `MAX` | `reference` | head reference |
//! | `TT`, `T1`, `TTIP`, `TONGUE_TIP` | `tongue_tip` | intraoral |
//! | `TB`, `T2`, `TBL`, `TONGUE_BLADE` | `tongue_blade` | intraoral |
//! | `TD`, `TM`, `T3`, `TONGUE_DORSUM` | `tongue_dorsum` | intraoral |
//! | `TR`, `T4`, `TONGUE_ROOT` | `tongue_root` | intraoral |
//! | `UI`, `UINC`, `UPPER_INCISOR` | `upper_incisor` | intraoral |
//! | `LI`, `LINC`, `LOWER_INCISOR` | `lower_incisor` | intraoral |
//!
//! Left and right are the speaker's own. `ML` is "mouth left" (Haskins) and
//! `LLIP`/`RLIP` the left and right lip corners (as in the list of
//! conventions), never the lower lip. `TB` is the tongue blade in the table,
//! but conventions differ (vtl-synth calls its blade `TM` and its dorsum
//! `TB`): a corpus whose sensors differ says so in `[markers]`, which wins.
//!
//! A site is then looked up among the landmarks file's names
//! ([`Site::landmark_names`]): `upper_lip` is `upper_lip_center`, `chin`
//! is `chin_upper` (else `chin_lower`, `menton_chin`), and so on.
//! Intraoral sites (tongue, incisors) are never put on the skin and never
//! drive it; head references never drive the skin either, but their sites
//! (the nose tip) may anchor the placement.

use std::fmt;

/// An anatomical site of FORMAT.md v1.1's `[markers]` list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Site {
    UpperLip,
    LowerLip,
    LipCornerLeft,
    LipCornerRight,
    Chin,
    JawLeft,
    JawRight,
    CheekLeft,
    CheekRight,
    Nose,
    Forehead,
    TongueTip,
    TongueBlade,
    TongueDorsum,
    TongueRoot,
    UpperIncisor,
    LowerIncisor,
    Reference,
}

/// What a site's sensor is to the face.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SiteKind {
    /// On the skin, moving with the face: it drives the deformation.
    Skin,
    /// Inside the mouth (tongue, incisors): never on the skin, never drives it.
    Intraoral,
    /// A head sensor (nose, forehead, mastoids): head motion, not face motion.
    Reference,
}

impl Site {
    /// Every site, in FORMAT.md's order.
    pub const ALL: [Site; 18] = [
        Site::UpperLip,
        Site::LowerLip,
        Site::LipCornerLeft,
        Site::LipCornerRight,
        Site::Chin,
        Site::JawLeft,
        Site::JawRight,
        Site::CheekLeft,
        Site::CheekRight,
        Site::Nose,
        Site::Forehead,
        Site::TongueTip,
        Site::TongueBlade,
        Site::TongueDorsum,
        Site::TongueRoot,
        Site::UpperIncisor,
        Site::LowerIncisor,
        Site::Reference,
    ];

    /// The FORMAT.md name (`upper_lip`, `lip_corner_left`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Site::UpperLip => "upper_lip",
            Site::LowerLip => "lower_lip",
            Site::LipCornerLeft => "lip_corner_left",
            Site::LipCornerRight => "lip_corner_right",
            Site::Chin => "chin",
            Site::JawLeft => "jaw_left",
            Site::JawRight => "jaw_right",
            Site::CheekLeft => "cheek_left",
            Site::CheekRight => "cheek_right",
            Site::Nose => "nose",
            Site::Forehead => "forehead",
            Site::TongueTip => "tongue_tip",
            Site::TongueBlade => "tongue_blade",
            Site::TongueDorsum => "tongue_dorsum",
            Site::TongueRoot => "tongue_root",
            Site::UpperIncisor => "upper_incisor",
            Site::LowerIncisor => "lower_incisor",
            Site::Reference => "reference",
        }
    }

    /// The site of a FORMAT.md name (exact, lower case).
    pub fn parse(s: &str) -> Option<Site> {
        Site::ALL.into_iter().find(|x| x.as_str() == s)
    }

    /// Skin, intraoral or head reference.
    pub fn kind(self) -> SiteKind {
        match self {
            Site::TongueTip | Site::TongueBlade | Site::TongueDorsum | Site::TongueRoot | Site::UpperIncisor | Site::LowerIncisor => {
                SiteKind::Intraoral
            }
            Site::Nose | Site::Forehead | Site::Reference => SiteKind::Reference,
            _ => SiteKind::Skin,
        }
    }

    /// True for tongue and incisor sites.
    pub fn is_intraoral(self) -> bool {
        self.kind() == SiteKind::Intraoral
    }

    /// True for the lips and lip corners (the sites whose sensors sit on
    /// the skin point the landmark names, so they anchor the placement).
    pub fn is_lip(self) -> bool {
        matches!(self, Site::UpperLip | Site::LowerLip | Site::LipCornerLeft | Site::LipCornerRight)
    }

    /// True for the mandible's skin sites (chin, jaw sides).
    pub fn is_jaw(self) -> bool {
        matches!(self, Site::Chin | Site::JawLeft | Site::JawRight)
    }

    /// The landmarks-file names (markers, then landmarks) that stand for
    /// this site on a face, best first. Empty for sites no face file names.
    pub fn landmark_names(self) -> &'static [&'static str] {
        match self {
            Site::UpperLip => &["upper_lip_center"],
            Site::LowerLip => &["lower_lip_center"],
            Site::LipCornerLeft => &["lip_corner_left", "mouth_left_corner"],
            Site::LipCornerRight => &["lip_corner_right", "mouth_right_corner"],
            Site::Chin => &["chin_upper", "chin_lower", "menton_chin", "jaw_08_menton_chin"],
            Site::JawLeft => &["jaw_left", "jaw_10_left"],
            Site::JawRight => &["jaw_right", "jaw_06_right"],
            Site::CheekLeft => &["cheek_left"],
            Site::CheekRight => &["cheek_right"],
            Site::Nose => &["nose_tip"],
            Site::Forehead => &["forehead"],
            _ => &[],
        }
    }
}

impl fmt::Display for Site {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The alias table of the module documentation: an EMA or mocap marker
/// name's site, matched without regard to case.
pub fn alias(name: &str) -> Option<Site> {
    let n = name.trim().to_ascii_uppercase();
    let site = match n.as_str() {
        "UL" | "ULC" | "ULIP_C" | "UPPER_LIP" => Site::UpperLip,
        "LL" | "LLC" | "LLIP_C" | "LOWER_LIP" => Site::LowerLip,
        "LC_L" | "LCL" | "ML" | "LLIP" | "LMC" | "LIP_L" | "MOUTH_L" => Site::LipCornerLeft,
        "LC_R" | "LCR" | "MR" | "RLIP" | "RMC" | "LIP_R" | "MOUTH_R" => Site::LipCornerRight,
        "JAW" | "CHIN" | "MENTON" | "MNT" => Site::Chin,
        "JAWL" | "JAW_L" | "LJAW" => Site::JawLeft,
        "JAWR" | "JAW_R" | "RJAW" => Site::JawRight,
        "CHEEK_L" | "LCHEEK" => Site::CheekLeft,
        "CHEEK_R" | "RCHEEK" => Site::CheekRight,
        "NOSE" | "NT" => Site::Nose,
        "FH" | "FOREHEAD" => Site::Forehead,
        "REF" | "NAS" | "NASION" | "LMA" | "RMA" | "HEAD" | "MAX" => Site::Reference,
        "TT" | "T1" | "TTIP" | "TONGUE_TIP" => Site::TongueTip,
        "TB" | "T2" | "TBL" | "TONGUE_BLADE" => Site::TongueBlade,
        "TD" | "TM" | "T3" | "TONGUE_DORSUM" => Site::TongueDorsum,
        "TR" | "T4" | "TONGUE_ROOT" => Site::TongueRoot,
        "UI" | "UINC" | "UPPER_INCISOR" => Site::UpperIncisor,
        "LI" | "LINC" | "LOWER_INCISOR" => Site::LowerIncisor,
        _ => return None,
    };
    Some(site)
}

/// Where each positive corpus axis points on the speaker (FORMAT.md v1.1
/// `orientation`), as the rotation (or, for a left-handed corpus frame, the
/// reflection) from corpus axes to mesh axes: mesh +X = the speaker's left,
/// +Y = superior, +Z = anterior. Without `z` (midsagittal x/y data, whose
/// z is 0) the z axis is the third body axis, completing a right-handed frame.
pub fn mesh_from_orientation(x: &str, y: &str, z: Option<&str>) -> Result<[[f64; 3]; 3], String> {
    let dir = |s: &str| -> Result<[f64; 3], String> {
        Ok(match s {
            "left" => [1.0, 0.0, 0.0],
            "right" => [-1.0, 0.0, 0.0],
            "superior" => [0.0, 1.0, 0.0],
            "inferior" => [0.0, -1.0, 0.0],
            "anterior" => [0.0, 0.0, 1.0],
            "posterior" => [0.0, 0.0, -1.0],
            other => return Err(format!("`{other}` is not a direction (anterior, posterior, left, right, superior, inferior)")),
        })
    };
    let (a, b) = (dir(x)?, dir(y)?);
    let axis = |v: [f64; 3]| v.iter().position(|&c| c != 0.0).unwrap_or(0);
    if axis(a) == axis(b) {
        return Err(format!("x = \"{x}\" and y = \"{y}\" name the same body axis"));
    }
    let c = match z {
        Some(z) => dir(z)?,
        None => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
    };
    if axis(b) == axis(c) || axis(a) == axis(c) {
        return Err(format!("x = \"{x}\", y = \"{y}\", z = \"{}\" do not name three different body axes", z.unwrap_or("")));
    }
    // Columns are the mesh-frame directions of corpus x, y, z.
    Ok([0, 1, 2].map(|i| [a[i], b[i], c[i]]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliases_are_case_insensitive_and_sites_round_trip() {
        assert_eq!(alias("ul"), Some(Site::UpperLip));
        assert_eq!(alias("Lc_R"), Some(Site::LipCornerRight));
        assert_eq!(alias("ML"), Some(Site::LipCornerLeft));
        assert_eq!(alias("LLIP"), Some(Site::LipCornerLeft));
        assert_eq!(alias("tt").map(Site::kind), Some(SiteKind::Intraoral));
        assert_eq!(alias("REF").map(Site::kind), Some(SiteKind::Reference));
        assert_eq!(alias("nose_ring"), None);
        for s in Site::ALL {
            assert_eq!(Site::parse(s.as_str()), Some(s));
        }
    }

    #[test]
    fn orientation_rotation() {
        // Haskins/VTL: x anterior, y left, z superior: a proper rotation.
        let r = mesh_from_orientation("anterior", "left", Some("superior")).unwrap();
        assert_eq!(r, [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]);
        assert!(mesh_from_orientation("anterior", "posterior", Some("superior")).is_err());
        assert!(mesh_from_orientation("front", "left", Some("superior")).is_err());
        // Midsagittal (MOCHA: x anterior, y superior): z completes a right-handed
        // frame, anterior × superior = the speaker's right (mesh -X).
        let r = mesh_from_orientation("anterior", "superior", None).unwrap();
        assert_eq!(r, [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]);
        assert!(mesh_from_orientation("anterior", "posterior", None).is_err());
    }
}
