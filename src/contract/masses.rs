//! Which masses a model was built with, where each came from, and the
//! checks that catch a manifest's segments joined to the wrong masses.

use crate::dataset::Subject;
use crate::model::library::{self, MassSource, MassUse};
use crate::model::ModelError;
use std::collections::BTreeMap;

/// A model's masses may add up to this share away from what the model
/// carries of the subject's body mass before a warning.
pub const TOTAL_TOLERANCE: f64 = 0.05;

/// A manifest segment may differ from the model's own rule (scaling,
/// Winter's table) by this share before a warning.
pub const SEGMENT_TOLERANCE: f64 = 0.30;

/// Subjects named in a warning before "and N more".
const NAMED_SUBJECTS: usize = 4;

/// Warnings of one kind over subjects: the first subject's text, and
/// every subject it applies to.
#[derive(Default)]
struct Grouped(BTreeMap<String, (String, Vec<String>)>);

impl Grouped {
    fn add(&mut self, key: String, subject: &str, text: impl FnOnce() -> String) {
        let e = self.0.entry(key).or_insert_with(|| (text(), Vec::new()));
        e.1.push(subject.to_string());
    }

    fn texts(self, total: usize) -> Vec<String> {
        self.0
            .into_values()
            .map(|(text, subjects)| {
                if total <= 1 {
                    return text;
                }
                let mut names: Vec<String> =
                    subjects.iter().take(NAMED_SUBJECTS).cloned().collect();
                if subjects.len() > NAMED_SUBJECTS {
                    names.push(format!("and {} more", subjects.len() - NAMED_SUBJECTS));
                }
                format!(
                    "{text} (subject{} {})",
                    if subjects.len() > 1 { "s" } else { "" },
                    names.join(", ")
                )
            })
            .collect()
    }
}

/// The masses model `name` is built with for each of `subjects` (their
/// segments already renamed onto the model's masses), checked: a segment
/// that is no mass of the model, a segment far from the model's own rule,
/// masses that do not add up to what the model carries of the body.
/// Returns the warnings, each naming the subjects and the fix.
pub fn check(name: &str, subjects: &[Subject]) -> Result<Vec<String>, ModelError> {
    let (published, _) = library::by_name_with_masses(name, None)?;
    let masses: Vec<String> = library::masses_of(&published)
        .into_iter()
        .map(|(m, _)| m)
        .collect();
    let share = library::carried_share(name);
    let mut unknown = Grouped::default();
    let mut far = Grouped::default();
    let mut total = Grouped::default();
    for s in subjects {
        let (_, uses) = library::by_name_with_masses(name, Some(s))?;
        for key in s.segments_kg.iter().flatten().map(|(k, _)| k) {
            if !masses.contains(key) {
                unknown.add(key.clone(), &s.id, || {
                    format!(
                        "segments_kg `{key}` is no mass of model {name} (its masses: {}) and is not used; \
                         if it is one of them, say which with --sites {key}=<mass>",
                        masses.join(", ")
                    )
                });
            }
        }
        for u in &uses {
            if let MassSource::Segment { name: seg, rule_kg } = &u.source {
                let rel = u.kg / rule_kg - 1.0;
                if rel.abs() > SEGMENT_TOLERANCE {
                    far.add(u.mass.clone(), &s.id, || {
                        format!(
                            "segments_kg `{seg}` sets the model's {} mass to {:.3} kg, {:+.0} % from the {:.3} kg \
                             of the model's own rule: check that this segment is that mass (--sites names another)",
                            u.mass,
                            u.kg,
                            100.0 * rel,
                            rule_kg
                        )
                    });
                }
            }
        }
        if let Some(share) = share {
            let sum: f64 = uses.iter().map(|u| u.kg).sum();
            let expected = share * s.mass_kg;
            let rel = sum / expected - 1.0;
            if rel.abs() > TOTAL_TOLERANCE {
                total.add("total".into(), &s.id, || {
                    format!(
                        "model {name}'s masses add up to {sum:.1} kg, {:+.1} % from the {expected:.1} kg it carries \
                         of a {:.1} kg subject ({:.1} % of body mass): a manifest segment is likely joined to \
                         the wrong mass (see the masses above; --sites maps segments onto masses)",
                        100.0 * rel,
                        s.mass_kg,
                        100.0 * share
                    )
                });
            }
        }
    }
    let mut out = unknown.texts(subjects.len());
    out.extend(far.texts(subjects.len()));
    out.extend(total.texts(subjects.len()));
    Ok(out)
}

/// The masses of model `name` for the mean subject of `subjects`: mean
/// body mass, each segment the mean of the subjects that give it (the
/// population target's rule).
pub fn population_masses(name: &str, subjects: &[Subject]) -> Result<Vec<MassUse>, ModelError> {
    let n = subjects.len().max(1) as f64;
    let mut given: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for s in subjects {
        for (k, v) in s.segments_kg.iter().flatten() {
            let e = given.entry(k.clone()).or_default();
            e.0 += v;
            e.1 += 1;
        }
    }
    let mean = Subject {
        id: "population".into(),
        mass_kg: subjects.iter().map(|s| s.mass_kg).sum::<f64>() / n,
        height_cm: None,
        age_years: None,
        segments_kg: Some(
            given
                .into_iter()
                .map(|(k, (sum, c))| (k, sum / c as f64))
                .collect(),
        ),
    };
    Ok(library::by_name_with_masses(name, Some(&mean))?.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subject(id: &str, mass_kg: f64, segments: &[(&str, f64)]) -> Subject {
        Subject {
            id: id.into(),
            mass_kg,
            height_cm: None,
            age_years: None,
            segments_kg: Some(segments.iter().map(|(k, v)| (k.to_string(), *v)).collect()),
        }
    }

    #[test]
    fn a_lab_layout_warns_of_the_unknown_segment_the_far_one_and_the_total() {
        // Another lab: its lower_torso is the model's pelvis mass, its
        // abdomen the model's lower torso.
        let lab = subject(
            "S01",
            55.0,
            &[
                ("lower_torso", 12.733),
                ("abdomen", 8.588),
                ("upper_torso", 28.386),
                ("head", 5.290),
            ],
        );
        let w = check("boileau-rakheja-4dof", &[lab]).unwrap();
        assert_eq!(w.len(), 3, "{w:#?}");
        assert!(
            w[0].contains("`abdomen` is no mass")
                && w[0].contains("pelvis, lower_torso, upper_torso, head")
                && w[0].contains("--sites abdomen=<mass>"),
            "{}",
            w[0]
        );
        assert!(
            w[1].contains("lower_torso mass to 12.733 kg, +48 %"),
            "{}",
            w[1]
        );
        assert!(w[2].contains("59.1 kg, +7.5 %"), "{}", w[2]);
        // The same masses under the model's names: nothing to say.
        let right = subject(
            "S01",
            55.0,
            &[
                ("pelvis", 12.733),
                ("lower_torso", 8.588),
                ("upper_torso", 28.386),
                ("head", 5.290),
            ],
        );
        assert!(check("boileau-rakheja-4dof", &[right]).unwrap().is_empty());
    }

    #[test]
    fn the_bump_model_carries_winters_head_trunk_and_arms() {
        let s = |id, seg: &[(&str, f64)]| subject(id, 76.0, seg);
        let ok = [
            s("S01", &[("head", 6.156), ("trunk", 45.372)]),
            s("S02", &[]),
        ];
        assert!(check("bump-2dof", &ok).unwrap().is_empty());
        let heavy = [
            s("S01", &[("head", 6.156), ("trunk", 50.0)]),
            s("S02", &[("head", 6.156), ("trunk", 50.0)]),
        ];
        let w = check("bump-2dof", &heavy).unwrap();
        assert_eq!(w.len(), 1, "{w:#?}");
        assert!(w[0].contains("(subjects S01, S02)"), "{}", w[0]);
        // No reference subject: published masses, not checked.
        assert!(check("coermann-1dof", &[s("S01", &[])]).unwrap().is_empty());
    }
}
