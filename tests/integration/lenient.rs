//! The lenient reader: scrambled pastes rebuild the clean models exactly.

use crate::support::*;
use stockflow::lenient::fix;
use stockflow::report::Source;
use stockflow::{RunRequest, Session};

fn clean(name: &str) -> Session {
    session(&std::fs::read_to_string(root().join(format!("models/{name}.lst"))).unwrap())
}

fn repaired(path: &str) -> Session {
    let text = std::fs::read_to_string(root().join(path)).unwrap();
    let fixed = fix(&text);
    assert!(fixed.problems.is_empty(), "{}", fixed.report());
    session(&fixed.listing)
}

/// The clean model's own settings, for running the repaired one the same way.
fn same_settings(model: &Session) -> RunRequest {
    RunRequest {
        settings: model.model.settings.values.clone(),
        ..Default::default()
    }
}

fn assert_same_model(a: &Session, b: &Session) {
    assert_eq!(a.model.vars.len(), b.model.vars.len());
    for (x, y) in a.model.vars.iter().zip(&b.model.vars) {
        assert_eq!((&x.name, x.kind), (&y.name, y.kind));
        assert_eq!(x.expr, y.expr, "the equation of {}", x.name);
        assert_eq!(x.rate(), y.rate(), "the flow of {}", x.name);
    }
}

#[test]
fn the_papers_pasted_listing_rebuilds_the_ship_model() {
    let ship = clean("ship_autopilot");
    let pasted = repaired("models/ship_autopilot.pasted.txt");
    assert_same_model(&pasted, &ship);
    let request = same_settings(&ship);
    assert_eq!(
        pasted.table(&request).unwrap(),
        ship.table(&RunRequest::default()).unwrap()
    );
}

#[test]
fn scrambled_gallery_pastes_rebuild_their_models() {
    for name in ["sir_epidemic", "inventory_workforce"] {
        let model = clean(name);
        let pasted = repaired(&format!("tests/lenient/{name}.txt"));
        assert_same_model(&pasted, &model);
        assert_eq!(
            pasted.table(&same_settings(&model)).unwrap(),
            model.table(&RunRequest::default()).unwrap(),
            "{name}"
        );
    }
}

#[test]
fn the_report_names_every_kind_of_repair() {
    let text = std::fs::read_to_string(root().join("models/ship_autopilot.pasted.txt")).unwrap();
    let report = fix(&text).report();
    for expected in [
        "line 1: split `0ALFA11` into `0` and `ALFA11`",
        "line 1: split `DALFA11DTflow` into `DALFA11DT` and the keyword `flow`",
        "line 1: `BETA = 0` read as `init` (the keyword there was `flow`)",
        "joined `> =` into `>=`",
        "keyword `aux` inside an expression removed",
        "prose line skipped: `3. SIMULATION SCENARIO`",
    ] {
        assert!(
            report.contains(expected),
            "missing `{expected}` in\n{report}"
        );
    }
}

#[test]
fn a_name_the_paste_lost_is_named_with_its_users() {
    let text = std::fs::read_to_string(root().join("models/ship_autopilot.pasted.txt")).unwrap();
    let text = text.replace("U12MAX = 1", "");
    let shown = problems(&text);
    assert!(
        shown.starts_with(
            "error: `U12MAX` is used by U13 but defined nowhere\n  --> pasted.txt:51:16\n"
        ),
        "{shown}"
    );
    assert!(
        shown.ends_with("add a line such as `const U12MAX = ...`\n"),
        "{shown}"
    );
}

#[test]
fn a_paste_with_no_equations_is_a_problem_at_its_first_line_or_its_start() {
    for (text, place) in [
        ("", "pasted.txt:1:1"),
        ("   \n\n  \n", "pasted.txt:1:1"),
        ("\nsome words here\n", "pasted.txt:2:1"),
    ] {
        let shown = only_problem(text);
        assert!(
            shown.starts_with("error: no equations found") && shown.contains(place),
            "{text:?}: {shown}"
        );
    }
}

#[test]
fn a_problem_points_at_its_column_in_the_pasted_line_past_invisible_characters() {
    // A zero-width space before the name, and a typeset minus: each one character in the
    // pasted line, shown one column wide.
    let text = "init X = 1\nflow X = -dt*Y\naux Y = K\u{200b}*2 \u{2212} QQ\nconst K = 1\n";
    assert_eq!(
        problems(text),
        "error: `QQ` is used by Y but defined nowhere
 --> pasted.txt:3:16
  |
3 | aux Y = K\u{fffd}*2 \u{2212} QQ
  |                ^^ defined nowhere
  = note: the paste may have lost it: add a line such as `const QQ = ...`
"
    );
}

#[test]
fn a_misspelt_function_or_name_in_a_paste_gets_the_nearest_spelling() {
    let fixed =
        fix("init X = 1\nflow X = -dt*Y\naux Y = SQRTT(X)\naux Z = RATEE\nconst RATE = 2\n");
    let messages: Vec<&str> = fixed.problems.iter().map(|p| p.message.as_str()).collect();
    assert_eq!(
        messages,
        [
            "`SQRTT(` (in Y) is not a builtin function (did you mean `SQRT`?)",
            "`RATEE` is used by Z but defined nowhere (did you mean `RATE`?)"
        ]
    );
}

#[test]
fn the_strict_reader_refuses_the_paste_and_suggests_lenient() {
    let text = std::fs::read_to_string(root().join("models/ship_autopilot.pasted.txt")).unwrap();
    let Err(failed) = Session::compile(Source::new("pasted.txt", text)) else {
        panic!("the strict reader must refuse scrambled text")
    };
    assert!(
        failed.render().contains("try `--lenient`"),
        "{}",
        failed.render()
    );
}

#[test]
fn run_lenient_reads_the_paste_directly() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args([
            "run",
            "--lenient",
            "models/ship_autopilot.pasted.txt",
            "--stop",
            "200",
            "--dt",
            "0.01",
            "--save-every",
            "1",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let clean = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args(["run", "models/ship_autopilot.lst"])
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(out.stdout, clean.stdout);
    assert!(String::from_utf8_lossy(&out.stderr).contains("read as `init`"));
}

#[test]
fn init_as_a_function_and_lone_carriage_returns_survive_the_repair() {
    let text = "settings stop = 2, dt = 1\rinit L = 2\rflow L = +dt*1\raux A = INIT(L) // first\raux B = 3\r";
    let fixed = fix(text);
    assert!(
        fixed.listing.contains("aux A = INIT(L)\n"),
        "{}",
        fixed.listing
    );
    assert!(fixed.listing.contains("const B = 3\n"), "{}", fixed.listing);
}

#[test]
fn the_header_comments_are_kept_and_every_other_comment_is_reported_dropped() {
    let text = "// Decay.\n//   by hand\n\ninit X = 1\nflow X = -dt*R // out\naux R = X/2\n";
    let fixed = fix(text);
    assert!(
        fixed
            .listing
            .starts_with("// Decay.\n//   by hand\ninit X = 1\n"),
        "{}",
        fixed.listing
    );
    assert!(!fixed.listing.contains("out"), "{}", fixed.listing);
    let dropped = &fixed.repairs[..];
    assert_eq!(dropped.len(), 1, "{}", fixed.report());
    assert_eq!(
        (dropped[0].line, &*dropped[0].what),
        (5, "comment dropped: `// out`")
    );
}

#[test]
fn a_level_without_a_flow_among_its_two_equations_is_said_so() {
    let report = fix("init X = 1\nflow X = +dt*Y + X\naux Y = -X\n").report();
    assert!(
        report.contains("`X` has 2 equations and none is a sum of dt-terms, as a flow is"),
        "{report}"
    );
}

/// The paper's paste with `from` replaced by `to`, repaired.
fn pasted_with(from: &str, to: &str) -> stockflow::lenient::Fixed {
    let text = std::fs::read_to_string(root().join("models/ship_autopilot.pasted.txt")).unwrap();
    assert!(text.contains(from), "the paste has no `{from}`");
    fix(&text.replacen(from, to, 1))
}

/// The problems the reader finds in `text`, as shown against it under the name `pasted.txt`.
fn problems(text: &str) -> String {
    Source::new("pasted.txt", text).render_all(&fix(text).problems)
}

/// The one problem the reader finds in `text`, as shown: a question for the user, not a guess.
fn only_problem(text: &str) -> String {
    let fixed = fix(text);
    assert_eq!(fixed.problems.len(), 1, "{}", problems(text));
    problems(text)
}

/// The listing `text` is rebuilt into, which must need no fixing by hand.
fn rebuilt(text: &str) -> String {
    let fixed = fix(text);
    assert!(fixed.problems.is_empty(), "{}", fixed.report());
    fixed.listing
}

#[test]
fn a_page_number_after_a_name_or_bracket_is_skipped_and_reported() {
    for (from, to) in [
        ("U30 = K31*PSI10\n", "U30 = K31*PSI10\n\n12\n\n"),
        ("(.1,120)\n", "(.1,120)\n7\n"),
    ] {
        let fixed = pasted_with(from, to);
        assert!(fixed.problems.is_empty(), "{}", fixed.report());
        assert!(fixed.report().contains("page number skipped"));
        assert_same_model(&session(&fixed.listing), &clean("ship_autopilot"));
    }
}

#[test]
fn a_lone_number_after_a_number_is_refused_not_glued() {
    // A page number (`.05` then `12` made `.0512`) or the rest of a broken number: no guess.
    for (from, to, first, second) in [
        ("K2 = .05\n", "K2 = .05\n\n12\n\n", ".05", "12"),
        ("K1 = .05921136", "K1 = .0592\n1136", ".0592", "1136"),
    ] {
        let fixed = pasted_with(from, to);
        assert_eq!(fixed.problems.len(), 1, "{}", fixed.report());
        let problem = &fixed.problems[0];
        assert!(
            problem
                .message
                .starts_with(&format!("`{first}` and `{second}` stand side by side")),
            "{}",
            problem.message
        );
        assert_eq!(problem.related[0].1, format!("`{first}` is"));
    }
}

#[test]
fn a_wrapped_term_over_lower_case_names_is_kept() {
    let text = "settings start = 0, stop = 2, dt = 1\ninit stock = 10\nflow stock = +dt*inflow\n    -dt*outflow\nconst inflow = 1\nconst outflow = 3\n";
    let listing = rebuilt(text);
    assert!(
        listing.contains("flow stock = +dt*inflow-dt*outflow\n"),
        "{listing}"
    );
    assert!(
        !fix(text).report().contains("prose"),
        "{}",
        fix(text).report()
    );
}

#[test]
fn a_keyword_is_split_off_a_name_only_where_the_case_changes() {
    // `KINIT` is one name that the paste defines nowhere, not `K` and `init`.
    let text = "init STOCK = 10\nflow STOCK = -dt*DRAIN\naux DRAIN = STOCK/TAU + LEAK\naux LEAK = K*KINIT\nconst K = 0.1\nconst TAU = 5\n";
    assert!(only_problem(text).starts_with("error: `KINIT` is used by LEAK"));
}

#[test]
fn a_number_glued_to_a_name_like_an_exponent_is_split() {
    let text = "init E1 = 1E1 = +dt*RATEflow E2 = 0init E2 = +dt*RATE\naux RATE = 1\n";
    let listing = rebuilt(text);
    assert!(
        listing.starts_with("init E1 = 1\nflow E1 = +dt*RATE\ninit E2 = 0\n"),
        "{listing}"
    );
}

#[test]
fn a_number_like_an_exponent_before_a_comparison_stays_a_number() {
    for (text, kept) in [
        (
            "init X = 1\nflow X = -dt*R\naux R = 0.1*X*FLAG\naux FLAG = 1E2 = X\n",
            "aux FLAG = 1E2 = X\n",
        ),
        (
            "init X = 1\nflow X = -dt*R\naux R = IF(1E3 = X, 1, 0)\n",
            "aux R = IF(1E3 = X, 1, 0)\n",
        ),
    ] {
        let listing = rebuilt(text);
        assert!(listing.contains(kept), "{listing}");
    }
}

#[test]
fn short_captions_with_dashes_or_slashes_are_prose() {
    let text = std::fs::read_to_string(root().join("tests/lenient/sir_epidemic.txt")).unwrap();
    let table = "Table 2. The parameters of the epidemic in the lecture.";
    assert!(text.contains(table));
    for caption in [
        "Figure 2-1: block diagram.",
        "Units: people/day, see p. 12.",
        "Table 3 - parameters",
    ] {
        let listing = rebuilt(&text.replace(table, caption));
        assert_same_model(&session(&listing), &clean("sir_epidemic"));
    }
}

#[test]
fn a_wrapped_line_that_starts_with_and_continues_the_formula() {
    for and in ["AND X < 0.9", "and X < 0.9"] {
        let text =
            format!("init X = 1\nflow X = -dt*R\naux R = 0.1*FLAG\naux FLAG = X > 0.5\n{and}\n");
        let listing = rebuilt(&text);
        let joined = format!("aux FLAG = X > 0.5 {} X < 0.9\n", &and[..3]);
        assert!(listing.contains(&joined), "{listing}");
    }
}

#[test]
fn a_wrapped_line_that_starts_with_a_typeset_operator_is_kept() {
    // Read as prose before `−` became `-`, the term was lost: GAP = TARGET.
    for op in ["\u{2212}", "\u{2013}"] {
        let text = format!(
            "aux TARGET = STEP(1, 2)\naux GAP = TARGET\n{op} perceived\naux perceived = 1\n"
        );
        assert!(rebuilt(&text).contains("aux GAP = TARGET-perceived\n"));
    }
    let text = "aux A = 2\naux B = 3\naux C = A\n\u{d7} lower_case\naux lower_case = 1\n";
    assert!(rebuilt(text).contains("aux C = A*lower_case\n"));
}

#[test]
fn a_centred_page_number_or_page_header_inside_an_expression_is_skipped() {
    for mark in ["- 12 -", "\u{2013} 12 \u{2013}", "Page 3 of 12", "page 4"] {
        let text = format!(
            "init P = 10\nflow P = +dt*NET\naux NET = R*\n{mark}\nP*(1 - P/K)\nconst R = 0.4\nconst K = 1000\n"
        );
        assert!(rebuilt(&text).contains("aux NET = R*P*(1-P/K)\n"), "{mark}");
    }
}

#[test]
fn a_page_number_after_an_operator_is_refused_not_read_as_the_operand() {
    // `17` then `hares*hares`: a lower-case line after it was taken for prose, and the page
    // number became the operand.
    let text = "init hares = 30\nflow hares = -dt*EATEN\naux EATEN = 0.02*\n17\nhares*hares\n";
    let problem = only_problem(text);
    assert!(
        problem.starts_with("error: `17` and `hares` stand side by side")
            && problem.contains("--> pasted.txt:5:")
            && problem.contains("`17` is at pasted.txt:4:"),
        "{problem}"
    );
}

#[test]
fn a_keyword_glued_to_the_front_of_a_name_is_split_where_the_text_tells() {
    // SHIPPED is named elsewhere and flowSHIPPED is not: the keyword `flow`, glued on.
    let text = "init SHIPPED = 0 flowSHIPPED = +dt*RATE\naux RATE = 1\naux OUT = SHIPPED\n";
    assert!(rebuilt(text).starts_with("init SHIPPED = 0\nflow SHIPPED = +dt*RATE\n"));
    // With a keyword before it, it is a name of its own, as in a clean listing, unless the
    // text names the rest and not the whole.
    let text = "const initPop = 100\ninit Pop = initPop\nflow Pop = +dt*births\naux births = 0.1*Pop\naux flowRate = 2\naux Y = flowRate\n";
    let listing = rebuilt(text);
    assert!(
        listing.contains("const initPop = 100\n") && listing.contains("const flowRate = 2\n"),
        "{listing}"
    );
    let text = "init SHIPPED = 0\ninit flowSHIPPED = 4+dt*RATE\naux RATE = 1\n";
    let problem = only_problem(text);
    assert!(
        problem.starts_with("error: `flowSHIPPED` may be the keyword `flow`")
            && problem.contains("--> pasted.txt:2:6\n"),
        "{problem}"
    );
    // Neither named elsewhere, no keyword before it: a question for the user.
    let text = "aux TARGET = STEP(1, 2) auxGAP = TARGET - 1\n";
    let problem = only_problem(text);
    assert!(
        problem.starts_with("error: `auxGAP` may be the keyword `aux` glued to `GAP`")
            && problem.contains("--> pasted.txt:1:25\n"),
        "{problem}"
    );
    // A keyword before it and nothing against it: a name of its own.
    assert!(rebuilt("const initValue = 5\n").contains("const initValue = 5\n"));
}

#[test]
fn comments_wrapped_inits_and_comparisons_do_not_make_prose() {
    let text = "init Y = 10\nflow Y = +INFLOW*dt\n    - dt*DRAIN/TAU          // continuation lines are fine\nconst INFLOW = 1\nconst DRAIN = 3\nconst TAU = 2\n";
    assert!(rebuilt(text).contains("flow Y = +INFLOW*dt-dt*DRAIN/TAU\n"));
    let text =
        "init STOCK = 1\nflow STOCK = +dt*0.5*STOCK\naux GROWTH = STOCK - INIT\n    (STOCK)\n";
    assert!(rebuilt(text).contains("aux GROWTH = STOCK-INIT(STOCK)\n"));
    for op in ["<", ">", "<>"] {
        let text = format!(
            "init level = 1\nflow level = +dt*growth\naux growth = 0.5\naux above = level\n{op} limit\nconst limit = 1.5\n"
        );
        assert!(
            rebuilt(&text).contains(&format!("aux above = level {op} limit\n")),
            "{op}"
        );
    }
}

#[test]
fn characters_of_four_bytes_are_no_panic() {
    for text in ["const K = 2 \u{1d465}\naux Y = K\n", "aux \u{1f600} = 1\n"] {
        let fixed = fix(text);
        assert!(!fixed.problems.is_empty() || !fixed.listing.is_empty());
        let Err(failed) = Session::compile(Source::new("m.lst", text)) else {
            panic!("a listing with `{text}` built");
        };
        assert!(
            failed.render().contains("syntax error"),
            "{}",
            failed.render()
        );
    }
}

#[test]
fn text_before_the_first_equation_and_invisible_marks_are_passed_over() {
    for first in [
        "\u{feff}aux SPEED = 2*S",
        "MODEL: aux SPEED = 2*S",
        "• aux SPEED\u{200b} = 2*S",
    ] {
        let listing = rebuilt(&format!(
            "{first}\ninit S = 1\nflow S = +dt*R\nconst R = 1\n"
        ));
        assert!(listing.contains("aux SPEED = 2*S\n"), "{first}: {listing}");
    }
}

#[test]
fn an_invisible_character_inside_a_name_is_removed() {
    let fixed = pasted_with("K23 = 15", "K2\u{200b}3 = 15");
    assert!(fixed.problems.is_empty(), "{}", fixed.report());
    assert!(
        fixed
            .report()
            .contains("invisible characters removed: U+200B")
    );
    assert_same_model(&session(&fixed.listing), &clean("ship_autopilot"));
}

#[test]
fn prose_that_starts_with_settings_is_prose() {
    let text = "Settings used for the run are below.\nsettings stop = 2, dt = 1\naux X = 1\n";
    let listing = rebuilt(text);
    assert!(
        listing.starts_with("settings stop = 2, dt = 1\nconst X = 1\n"),
        "{listing}"
    );
    let fixed = fix(text);
    assert!(
        fixed
            .report()
            .contains("prose line skipped: `Settings used"),
        "{}",
        fixed.report()
    );
}

#[test]
fn typeset_minus_and_times_signs_and_word_operators_are_read() {
    let text = "aux X = IF(TIME > 1 AND TIME = 3, 1, 0)\naux Y = 2\u{d7}X \u{2212} 1 \u{2013} X\n";
    let listing = rebuilt(text);
    assert!(
        listing.contains("aux X = IF(TIME > 1 AND TIME = 3, 1, 0)\naux Y = 2*X-1-X\n"),
        "{listing}"
    );
    assert!(
        fix(text)
            .report()
            .contains("`\u{2212}` (U+2212) read as `-`")
    );
}
