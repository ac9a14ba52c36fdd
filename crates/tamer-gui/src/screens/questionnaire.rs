//! A questionnaire form: one widget per item in the order the engine gives, the count of
//! answered items, and Submit, enabled only when the instrument finds nothing missing.
//! Every widget is reachable with Tab and set with the arrow keys, Space or typing.

use super::condition_name;
use egui::{Color32, RichText, Ui};
use std::collections::BTreeMap;
use tamer_learner::Condition;
use tamer_questionnaires::{Answers, Instrument, Item, Response, ResponseScale};

/// What is typed into a free-text choice ("Other: ...") before it is a valid answer.
#[derive(Clone, Debug, Default, PartialEq)]
struct FreeTextChoice {
    /// The choice's id.
    choice: String,
    /// The words typed so far.
    text: String,
}

/// The answers being given on one questionnaire stage, and the text typed on the way to
/// them (a number field holds text that may not parse yet).
#[derive(Default)]
pub struct Form {
    /// (instrument id, stage index) the answers belong to.
    key: Option<(String, usize)>,
    answers: Answers,
    /// Number fields' text, by item id.
    number_text: BTreeMap<String, String>,
    /// Free-text choices picked, by item id.
    free_text: BTreeMap<String, FreeTextChoice>,
}

/// What the engine published for a questionnaire stage.
pub struct FormScreen<'a> {
    /// The stage index (a new stage starts a blank form).
    pub stage: usize,
    /// The instrument.
    pub instrument: &'a Instrument,
    /// The order to show its items in.
    pub item_order: &'a [usize],
    /// The condition just finished.
    pub condition: Option<Condition>,
    /// Why the last submission was refused.
    pub problems: Option<&'a str>,
}

impl Form {
    /// Draws the form; returns the answers when Submit is pressed on a complete form.
    pub fn ui(&mut self, ui: &mut Ui, screen: &FormScreen<'_>) -> Option<Answers> {
        let instrument = screen.instrument;
        let key = (instrument.id.clone(), screen.stage);
        if self.key.as_ref() != Some(&key) {
            *self = Form {
                key: Some(key),
                ..Form::default()
            };
        }
        let answered = instrument
            .items
            .iter()
            .filter(|item| self.answers.get(&item.id).is_some())
            .count();
        let complete = instrument.answer_problems(&self.answers).is_empty();
        let mut submit = false;
        egui::Panel::bottom("form-submit").show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label(format!("Answered {answered} of {}", instrument.items.len()));
                let button = ui.add_enabled(
                    complete,
                    egui::Button::new(RichText::new("Submit").size(18.0)),
                );
                submit = button.clicked();
                if !complete {
                    ui.label("Answer every item to submit.");
                }
            });
            if let Some(p) = screen.problems {
                ui.colored_label(Color32::RED, p);
            }
        });
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading(&instrument.title);
                if let Some(c) = screen.condition {
                    ui.label(format!(
                        "About the round you just finished ({}).",
                        condition_name(c)
                    ));
                }
                ui.label(&instrument.instructions);
                ui.add_space(8.0);
                for (n, &i) in screen.item_order.iter().enumerate() {
                    ui.separator();
                    self.item(ui, n + 1, &instrument.items[i]);
                }
            });
        });
        (submit && complete).then(|| self.answers.clone())
    }

    /// One item and its answer widget.
    fn item(&mut self, ui: &mut Ui, number: usize, item: &Item) {
        let answered = self.answers.get(&item.id).is_some();
        let mark = if answered { "" } else { "  (not answered)" };
        let question = ui.label(RichText::new(format!("{number}. {}{mark}", item.text)).size(16.0));
        if let Some(help) = &item.help {
            ui.small(help);
        }
        match &item.scale {
            ResponseScale::Likert { points } => {
                ui.horizontal_wrapped(|ui| {
                    for p in points {
                        let label = match &p.label {
                            Some(l) => format!("{} {l}", p.value),
                            None => p.value.to_string(),
                        };
                        let v = p.value as f64;
                        let selected = self.answers.get(&item.id) == Some(&Response::Number(v));
                        if ui.radio(selected, label).clicked() {
                            self.answers.set(item.id.clone(), v);
                        }
                    }
                });
            }
            ResponseScale::Slider {
                min,
                max,
                step,
                low_label,
                high_label,
            } => {
                let mut value = match self.answers.get(&item.id) {
                    Some(Response::Number(v)) => *v,
                    _ => (min + max) / 2.0,
                };
                ui.horizontal(|ui| {
                    ui.label(low_label);
                    let slider = egui::Slider::new(&mut value, *min..=*max)
                        .step_by(*step)
                        .show_value(answered)
                        .text(item.id.clone());
                    let r = ui.add_sized([420.0, 20.0], slider);
                    ui.label(high_label);
                    if r.changed() || r.clicked() || r.drag_stopped() {
                        let snapped =
                            (min + ((value - min) / step).round() * step).clamp(*min, *max);
                        self.answers.set(item.id.clone(), snapped);
                    }
                });
            }
            ResponseScale::Pairwise { options } => {
                ui.horizontal(|ui| {
                    for o in options {
                        let selected =
                            self.answers.get(&item.id) == Some(&Response::Choice(o.id.clone()));
                        if ui.radio(selected, &o.label).clicked() {
                            self.answers.set(item.id.clone(), o.id.as_str());
                        }
                    }
                });
            }
            ResponseScale::Choice { choices } => {
                ui.horizontal_wrapped(|ui| {
                    for c in choices {
                        let chosen = match self.answers.get(&item.id) {
                            Some(Response::Choice(id)) => id == &c.id,
                            Some(Response::ChoiceWithText { choice, .. }) => choice == &c.id,
                            _ => self
                                .free_text
                                .get(&item.id)
                                .is_some_and(|f| f.choice == c.id),
                        };
                        if ui.radio(chosen, &c.label).clicked() {
                            self.answers.clear(&item.id);
                            self.free_text.remove(&item.id);
                            if c.free_text {
                                self.free_text.insert(
                                    item.id.clone(),
                                    FreeTextChoice {
                                        choice: c.id.clone(),
                                        text: String::new(),
                                    },
                                );
                            } else {
                                self.answers.set(item.id.clone(), c.id.as_str());
                            }
                        }
                    }
                });
                if let Some(free) = self.free_text.get_mut(&item.id) {
                    ui.horizontal(|ui| {
                        let label = ui.label("In your own words:");
                        ui.text_edit_singleline(&mut free.text)
                            .labelled_by(label.id);
                    });
                    let text = free.text.trim();
                    if text.is_empty() {
                        self.answers.clear(&item.id);
                    } else {
                        self.answers.set(
                            item.id.clone(),
                            Response::ChoiceWithText {
                                choice: free.choice.clone(),
                                text: text.to_owned(),
                            },
                        );
                    }
                }
            }
            ResponseScale::Number { unit, .. } => {
                let text = self.number_text.entry(item.id.clone()).or_default();
                ui.horizontal(|ui| {
                    ui.add(egui::TextEdit::singleline(text).desired_width(80.0))
                        .labelled_by(question.id);
                    if let Some(u) = unit {
                        ui.label(u);
                    }
                });
                match text.trim().parse::<f64>() {
                    Ok(v) if item.scale.check(&Response::Number(v)).is_ok() => {
                        self.answers.set(item.id.clone(), v);
                    }
                    _ => {
                        if !text.trim().is_empty() {
                            ui.colored_label(Color32::RED, "Not a number this question allows.");
                        }
                        self.answers.clear(&item.id);
                    }
                }
            }
        }
    }
}
