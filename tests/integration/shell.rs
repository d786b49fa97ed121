//! Shell conventions: completions, a man page, the spellings xsv users type, a delimiter
//! on the command line.

use crate::common::{ok, ulmd};

fn log() -> String {
    ok(&["simulate", "--duration-s", "0.5"], None)
}

#[test]
fn completions_and_a_man_page_are_printed() {
    for (shell, marker) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef ulmd"),
        ("fish", "complete -c ulmd"),
        ("powershell", "Register-ArgumentCompleter"),
    ] {
        let out = ok(&["completions", shell], None);
        assert!(out.contains(marker), "{shell}: {}", &out[..out.len().min(200)]);
        assert!(out.contains("simulate"), "{shell} completes the subcommands");
    }
    let man = ok(&["man"], None);
    assert!(
        man.contains(".TH ulmd 1") && man.contains("simulate"),
        "{}",
        &man[..200]
    );
    assert_eq!(ulmd(&["completions", "tcsh"], None).status.code(), Some(2));
}

#[test]
fn no_headers_and_a_delimiter_flag_read_the_same_log() {
    let text = log();
    let want = ok(&["run"], Some(text.as_bytes()));
    let body: String = text.lines().skip(1).map(|l| format!("{l}\n")).collect();
    assert_eq!(ok(&["run", "--no-headers"], Some(body.as_bytes())), want);
    assert_eq!(ok(&["run", "--no-header"], Some(body.as_bytes())), want);
    for (d, sep) in [(";", ";"), ("\\t", "\t"), ("|", "|")] {
        let other = text.replace(',', sep);
        assert_eq!(ok(&["run", "-d", d], Some(other.as_bytes())), want, "{d:?}");
        assert_eq!(ok(&["run", "--delimiter", d], Some(other.as_bytes())), want, "{d:?}");
    }
    assert_eq!(ulmd(&["run", "-d", "ab"], Some(text.as_bytes())).status.code(), Some(2));
}
