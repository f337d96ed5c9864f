//! A model's fitted estimators by name, and their place in the model file.
//!
//! In the file each is a top-level field named after its estimator: first
//! the paper's two in the order version 1 wrote them (`linear`, `neural`),
//! then those beyond the paper in the registry's order. A field that names
//! no estimator is an error, as is a missing paper estimator; `null` is
//! read as absent.

use std::fmt;

use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{Estimator, Fitted};

/// The order version 1 wrote the paper's estimators in.
const PAPER_FILE_ORDER: [Estimator; 2] = [Estimator::Linear, Estimator::Neural];

/// A model's fitted estimators, at most one per estimator, the paper's
/// always there; kept in [`Estimator::ALL`]'s order.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedSet(Vec<Fitted>);

impl FittedSet {
    /// The set of `fitted`, or why it cannot be a model's: a repeated
    /// estimator or a missing paper one.
    pub fn new(mut fitted: Vec<Fitted>) -> Result<Self, String> {
        fitted.sort_by_key(|f| f.estimator());
        if let Some(w) = fitted.windows(2).find(|w| w[0].estimator() == w[1].estimator()) {
            return Err(format!("two `{}` estimators", w[0].estimator().name()));
        }
        if let Some(e) = Estimator::PAPER.iter().find(|e| !fitted.iter().any(|f| f.estimator() == **e)) {
            return Err(format!("missing field `{}`", e.name()));
        }
        Ok(Self(fitted))
    }

    /// The estimators held, in [`Estimator::ALL`]'s order.
    pub fn estimators(&self) -> Vec<Estimator> {
        self.0.iter().map(Fitted::estimator).collect()
    }

    pub fn get(&self, estimator: Estimator) -> Option<&Fitted> {
        self.0.iter().find(|f| f.estimator() == estimator)
    }

    /// The fitted estimators in the model file's order.
    pub fn in_file_order(&self) -> impl Iterator<Item = &Fitted> {
        let extra = self.0.iter().filter(|f| !Estimator::PAPER.contains(&f.estimator()));
        PAPER_FILE_ORDER.iter().filter_map(|e| self.get(*e)).chain(extra)
    }
}

impl Serialize for FittedSet {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for f in self.in_file_order() {
            map.serialize_entry(f.estimator().name(), f)?;
        }
        map.end()
    }
}

struct SetVisitor;

impl<'de> Visitor<'de> for SetVisitor {
    type Value = FittedSet;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("fitted estimators by name")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<FittedSet, A::Error> {
        use serde::de::Error;
        let mut fitted = Vec::new();
        while let Some(key) = map.next_key::<String>()? {
            let Some(est) = Estimator::ALL.iter().copied().find(|e| e.name() == key) else {
                return Err(A::Error::custom(format!("unknown field `{key}`")));
            };
            fitted.extend(est.next_fitted(&mut map)?);
        }
        FittedSet::new(fitted).map_err(A::Error::custom)
    }
}

impl<'de> Deserialize<'de> for FittedSet {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<FittedSet, D::Error> {
        d.deserialize_map(SetVisitor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Linear, Neural, linear, neural};

    fn linear_map() -> Linear {
        Linear { inputs: 1, outputs: 1, weights: vec![2.0], bias: vec![0.5], ridge: 0.0 }
    }

    fn nets() -> Neural {
        let scaling = neural::MinMax { min: vec![0.0], gain: vec![1.0] };
        Neural { inputs: 1, hidden: 1, input_scaling: scaling.clone(), target_scaling: scaling, nets: Vec::new() }
    }

    fn set_with_ridge() -> FittedSet {
        FittedSet::new(vec![Fitted::Ridge(linear_map()), Fitted::Neural(nets()), Fitted::Linear(linear_map())]).unwrap()
    }

    #[test]
    fn the_file_order_is_linear_neural_then_the_registry() {
        let set = set_with_ridge();
        assert_eq!(set.estimators(), [Estimator::Neural, Estimator::Linear, Estimator::Ridge]);
        let order: Vec<Estimator> = set.in_file_order().map(Fitted::estimator).collect();
        assert_eq!(order, [Estimator::Linear, Estimator::Neural, Estimator::Ridge]);
        let text = serde_json::to_string(&set).unwrap();
        let at = |k: &str| text.find(&format!("\"{k}\":{{")).unwrap();
        assert!(at("linear") < at("neural") && at("neural") < at("ridge"), "{text}");
        let back: FittedSet = serde_json::from_str(&text).unwrap();
        assert_eq!(back, set);
        assert!(set.get(Estimator::Mlp).is_none());
        assert!(matches!(set.get(Estimator::Ridge), Some(Fitted::Ridge(l)) if *l == linear_map()));
        let _ = linear::LinearEstimator;
    }

    #[test]
    fn unknown_repeated_and_missing_estimators_are_refused_and_null_is_absent() {
        let mut v = serde_json::to_value(set_with_ridge()).unwrap();
        v["mlp"] = serde_json::Value::Null;
        let back: FittedSet = serde_json::from_value(v.clone()).unwrap();
        assert_eq!(back.estimators(), [Estimator::Neural, Estimator::Linear, Estimator::Ridge]);
        v["lstm"] = 1.into();
        let e = serde_json::from_value::<FittedSet>(v).unwrap_err().to_string();
        assert!(e.contains("unknown field `lstm`"), "{e}");
        let mut v = serde_json::to_value(set_with_ridge()).unwrap();
        v.as_object_mut().unwrap().remove("neural");
        let e = serde_json::from_value::<FittedSet>(v).unwrap_err().to_string();
        assert!(e.contains("missing field `neural`"), "{e}");
        let e = FittedSet::new(vec![Fitted::Linear(linear_map()), Fitted::Neural(nets()), Fitted::Linear(linear_map())]).unwrap_err();
        assert!(e.contains("two `linear`"), "{e}");
    }

    #[test]
    fn registry_names_are_the_serde_names_and_parse_back() {
        for &e in Estimator::ALL {
            assert_eq!(serde_json::to_string(&e).unwrap(), format!("\"{}\"", e.name()));
            assert_eq!(Estimator::parse(e.name()).unwrap(), e);
            assert!(!e.about().is_empty());
        }
        assert_eq!(Estimator::names(Estimator::ALL), "neural, linear, ridge, mlp, tcn");
        assert_eq!(Estimator::PAPER, [Estimator::Neural, Estimator::Linear]);
        assert!(Estimator::parse("lstm").unwrap_err().to_string().contains("estimators: neural, linear, ridge, mlp, tcn"));
        let uses: Vec<bool> = Estimator::ALL.iter().map(|e| e.uses_context()).collect();
        assert_eq!(uses, [false, false, true, true, false]);
    }
}
