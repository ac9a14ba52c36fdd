//! The GUI driven as a participant and an experimenter would drive it: egui_kittest feeds
//! clicks and key presses through egui's input path into the real app, whose worker runs the
//! real study engine on a virtual clock; the tests assert what the screen shows and what the
//! engine logged.

use crate::common;

use common::{advance, click, harness, repo, shows, sync};
use egui_kittest::kittest::{NodeT, Queryable};
use tamer_questionnaires::Response;
use tamer_study::{Event, FeedbackSource, read_log};

/// The key feedback in a session log: (session time, value) in the order it was given.
fn key_feedback(log: &std::path::Path) -> Vec<(f64, f64)> {
    read_log(log)
        .unwrap()
        .records
        .iter()
        .filter_map(|r| match &r.event {
            Event::Feedback {
                value,
                source: FeedbackSource::Key,
                ..
            } => Some((r.time, *value)),
            _ => None,
        })
        .collect()
}

/// The questionnaire forms a session log accepted, in order.
fn submitted_forms(log: &std::path::Path) -> Vec<tamer_questionnaires::Answers> {
    read_log(log)
        .unwrap()
        .records
        .iter()
        .filter_map(|r| match &r.event {
            Event::Questionnaire { answers, .. } => Some(answers.clone()),
            _ => None,
        })
        .collect()
}

/// The label of a SUS radio button: "1 Strongly disagree", "2", "3", "4", "5 Strongly agree".
fn sus_label(value: i64) -> String {
    match value {
        1 => "1 Strongly disagree".to_owned(),
        5 => "5 Strongly agree".to_owned(),
        v => v.to_string(),
    }
}

#[test]
fn start_screen_shows_protocol_order_models_and_keys() {
    let data = tempfile::tempdir().unwrap();
    let (mut h, _clock) = harness(
        &repo().join("study_protocols/demo.json"),
        data.path(),
        false,
    );
    sync(&mut h);
    assert!(shows(&h, "tamer-lab: start a session"));
    // The protocol picker, labelled "Protocol", shows the demo's file and title.
    let picker = h.get_by_role(egui::accesskit::Role::ComboBox);
    let picker = format!("{:?}", picker.accesskit_node());
    assert!(picker.contains("demo.json: Five-minute demo"), "{picker}");
    assert!(picker.contains("Protocol"), "{picker}");
    // The demo's fixed order, for the generated first participant.
    assert!(shows(&h, "Condition order for P01: deep-tamer -> nlp"));
    // The demo's keys, most positive first, with what they mean.
    assert!(shows(&h, "Page Up"));
    assert!(shows(&h, "+2: very good"));
    assert!(shows(&h, "-1: bad"));
    assert!(shows(&h, "hold to talk"));
    // Model status: installed, or the command that installs them.
    assert!(shows(&h, "Installed.") || shows(&h, "tamer-lab models install"));
    // Headless: the microphone is off and says so.
    assert!(shows(&h, "Microphone: off"));
    let start = h.get_by_label("Start session");
    assert!(!start.accesskit_node().is_disabled());
    let resume = h.get_by_label("Resume session");
    assert!(
        resume.accesskit_node().is_disabled(),
        "nothing to resume yet"
    );
}

/// Starts the demo session and walks through consent and the practice instructions.
fn to_practice(h: &mut egui_kittest::Harness<'static, tamer_gui::GuiApp>) {
    click(h, "Start session");
    assert!(shows(h, "Welcome"), "the consent screen follows the start");
    click(h, "I agree: continue");
    assert!(shows(h, "Practice"));
    click(h, "Continue");
    assert!(
        shows(h, "Practice (Teaching with keys)"),
        "the practice training screen's HUD"
    );
}

#[test]
fn key_presses_flash_their_value_and_reach_the_engine() {
    let data = tempfile::tempdir().unwrap();
    let (mut h, clock) = harness(
        &repo().join("study_protocols/demo.json"),
        data.path(),
        false,
    );
    to_practice(&mut h);
    assert!(shows(&h, "Feedback: -"), "no feedback yet");
    advance(&mut h, &clock, 1.0);

    h.key_press(egui::Key::ArrowUp);
    h.run_steps(1);
    sync(&mut h);
    assert!(
        shows(&h, "Feedback +1.0 (key)"),
        "the flash shows the up arrow's +1"
    );

    // The flash lasts 1.5 s on the session clock.
    advance(&mut h, &clock, 1.0);
    assert!(shows(&h, "Feedback +1.0 (key)"));
    advance(&mut h, &clock, 0.6);
    assert!(shows(&h, "Feedback: -"), "the flash is gone after 1.6 s");

    h.key_press(egui::Key::PageDown);
    h.run_steps(1);
    sync(&mut h);
    assert!(shows(&h, "Feedback -2.0 (key)"));
    // A key the protocol does not map gives no feedback.
    h.key_press(egui::Key::A);
    h.run_steps(1);
    sync(&mut h);
    assert!(shows(&h, "Feedback -2.0 (key)"));

    let log = h.state().published().session.clone().unwrap().log_path;
    // Up at t = 1 s, Page Down at t = 2.6 s, nothing else.
    assert_eq!(key_feedback(&log), vec![(1.0, 1.0), (2.6, -2.0)]);
}

#[test]
fn experimenter_pause_stops_the_clock_and_abort_is_recorded() {
    let data = tempfile::tempdir().unwrap();
    let (mut h, clock) = harness(
        &repo().join("study_protocols/demo.json"),
        data.path(),
        false,
    );
    to_practice(&mut h);
    click(&mut h, "Pause");
    assert!(shows(&h, "Paused by the experimenter"));
    advance(&mut h, &clock, 5.0);
    click(&mut h, "Resume");
    assert!(!shows(&h, "Paused by the experimenter"));
    click(&mut h, "Abort");
    click(&mut h, "Abort session");
    assert!(shows(&h, "recorded as aborted"));
    let log = h.state().published().session.clone().unwrap().log_path;
    let records = read_log(&log).unwrap().records;
    assert!(matches!(
        records.last().unwrap().event,
        Event::SessionAborted
    ));
}

#[test]
fn questionnaire_cannot_be_submitted_incomplete_and_answers_reach_the_engine() {
    let data = tempfile::tempdir().unwrap();
    let (mut h, _clock) = harness(
        &repo().join("study_protocols/demo.json"),
        data.path(),
        false,
    );
    to_practice(&mut h);
    // Skip the practice, start the first condition, skip it: its evaluation runs and the
    // SUS form follows.
    click(&mut h, "Skip to questionnaire");
    assert!(shows(&h, "Next: Teaching with keys"));
    click(&mut h, "Continue");
    click(&mut h, "Skip to questionnaire");
    assert!(shows(&h, "Usability (System Usability Scale)"));
    assert!(shows(&h, "Answered 0 of 10"));

    assert!(h.get_by_label("Submit").accesskit_node().is_disabled());
    // Answer items 1..9 with 1, 2, 3, 4, 5, 1, 2, 3, 4 (radio labels "1 Strongly
    // disagree", "2", "3", "4", "5 Strongly agree" per item, so the n-th radio with a
    // label belongs to item n).
    let chosen: Vec<i64> = (0..10).map(|i| i % 5 + 1).collect();
    for (item, &v) in chosen.iter().enumerate().take(9) {
        h.get_all_by_role_and_label(egui::accesskit::Role::RadioButton, &sus_label(v))
            .nth(item)
            .unwrap()
            .click();
        h.run_steps(2);
    }
    sync(&mut h);
    assert!(shows(&h, "Answered 9 of 10"));
    assert!(h.get_by_label("Submit").accesskit_node().is_disabled());
    // A click on the disabled button sends nothing.
    h.get_by_label("Submit").click();
    h.run_steps(2);
    sync(&mut h);
    assert!(shows(&h, "Usability (System Usability Scale)"));

    h.get_all_by_role_and_label(egui::accesskit::Role::RadioButton, &sus_label(chosen[9]))
        .nth(9)
        .unwrap()
        .click();
    h.run_steps(2);
    assert!(!h.get_by_label("Submit").accesskit_node().is_disabled());
    click(&mut h, "Submit");
    assert!(shows(&h, "Next: Teaching with speaking"));

    let log = h.state().published().session.clone().unwrap().log_path;
    let records = read_log(&log).unwrap().records;
    let answers = submitted_forms(&log);
    assert_eq!(answers.len(), 1, "one form accepted");
    for (i, &v) in chosen.iter().enumerate() {
        assert_eq!(
            answers[0].get(&format!("sus{}", i + 1)),
            Some(&Response::Number(v as f64)),
            "sus{}",
            i + 1
        );
    }
    assert!(
        !records
            .iter()
            .any(|r| matches!(r.event, Event::AnswersRejected { .. })),
        "nothing incomplete was ever sent"
    );
}

/// Presses Tab until the `nth` widget with `role` and `label` has the focus, as a
/// participant without a mouse would; fails if 200 presses never reach it.
fn tab_to(
    h: &mut egui_kittest::Harness<'static, tamer_gui::GuiApp>,
    role: egui::accesskit::Role,
    label: &str,
    nth: usize,
) {
    for _ in 0..200 {
        let target = h
            .get_all_by_role_and_label(role, label)
            .nth(nth)
            .unwrap_or_else(|| panic!("no {role:?} #{nth} labelled {label:?}"))
            .accesskit_node()
            .id();
        let focused = h
            .query_by(|n| n.is_focused())
            .map(|n| n.accesskit_node().id());
        if focused == Some(target) {
            return;
        }
        h.key_press(egui::Key::Tab);
        h.run_steps(1);
    }
    panic!("Tab never reached {role:?} #{nth} labelled {label:?}");
}

#[test]
fn a_whole_session_can_be_run_from_the_keyboard_alone() {
    use common::press;
    use egui::Key::{ArrowDown, ArrowUp, Enter, Space};
    use egui::accesskit::Role;
    let data = tempfile::tempdir().unwrap();
    let (mut h, clock) = harness(
        &repo().join("study_protocols/demo.json"),
        data.path(),
        false,
    );
    sync(&mut h);
    // Start: Tab to the button, Enter presses it.
    tab_to(&mut h, Role::Button, "Start session", 0);
    press(&mut h, Enter);
    assert!(shows(&h, "Welcome"), "Enter on the focused start button");
    // Consent and the practice instructions: Enter with nothing focused.
    press(&mut h, Enter);
    assert!(shows(&h, "Practice"), "Enter agrees");
    press(&mut h, Enter);
    assert!(shows(&h, "Practice (Teaching with keys)"));
    advance(&mut h, &clock, 1.0);
    press(&mut h, ArrowUp);
    advance(&mut h, &clock, 25.0);
    assert!(shows(&h, "Next: Teaching with keys"), "practice ended");
    press(&mut h, Enter);
    advance(&mut h, &clock, 2.0);
    press(&mut h, ArrowDown);
    // The 1.5-minute block, then its evaluation runs and the SUS form.
    advance(&mut h, &clock, 95.0);
    for (form, condition_next) in [(0, Some("Next: Teaching with speaking")), (1, None)] {
        assert!(
            shows(&h, "Usability (System Usability Scale)"),
            "form {form} is on screen"
        );
        // Tab to each item's chosen radio button and select it with Space.
        for item in 0..10 {
            tab_to(
                &mut h,
                Role::RadioButton,
                &sus_label((item + form) % 5 + 1),
                item as usize,
            );
            h.key_press(Space);
            h.run_steps(2);
        }
        assert!(shows(&h, "Answered 10 of 10"));
        tab_to(&mut h, Role::Button, "Submit", 0);
        press(&mut h, Enter);
        if let Some(next) = condition_next {
            assert!(shows(&h, next), "the form was submitted");
            press(&mut h, Enter);
            // The spoken block runs its time (push-to-talk, nobody talks) to its form.
            advance(&mut h, &clock, 95.0);
        }
    }
    assert!(shows(&h, "Thank you"), "the debrief follows the last form");
    press(&mut h, Enter);
    assert!(shows(&h, "Session ended"));
    tab_to(&mut h, Role::Button, "Back to the start screen", 0);
    press(&mut h, Enter);
    assert!(shows(&h, "tamer-lab: start a session"));

    // The log holds the session as the keyboard drove it.
    let log = tamer_study::log_path(data.path(), "demo", "P01");
    let keys: Vec<f64> = key_feedback(&log).iter().map(|&(_, value)| value).collect();
    assert_eq!(
        keys,
        vec![1.0, -1.0],
        "the up arrow in practice, the down arrow in the block"
    );
    let forms = submitted_forms(&log);
    assert_eq!(forms.len(), 2, "both SUS forms were submitted");
    for (form, answers) in forms.iter().enumerate() {
        for item in 0..10 {
            assert_eq!(
                answers.get(&format!("sus{}", item + 1)),
                Some(&Response::Number(((item + form) % 5 + 1) as f64)),
                "form {form}, sus{}",
                item + 1
            );
        }
    }
    let records = read_log(&log).unwrap().records;
    assert!(matches!(
        records.last().unwrap().event,
        Event::SessionFinished
    ));
}
