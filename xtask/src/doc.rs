//! The FMU's documentation page (documentation/index.html): one markdown document, rendered to
//! HTML by pulldown-cmark. It is assembled from modelDescription.xml (the variable and log
//! category tables, the capabilities) and from the repository's own documentation: the README's
//! time-step monitor section (the formulas), the summary of docs/accuracy.md (which thresholds to
//! pick) and docs/scenes.md (the scene-file reference), so a user who has only the .fmu has them.
//!
//! Links into the repository mean nothing inside an FMU: relative links keep their text only and
//! relative images are left out. Headings get GitHub-style ids, so in-page links (`#scene-files`)
//! work.

use std::fmt::Write as _;
use std::path::Path;

use pulldown_cmark::{CowStr, Event, Options, Parser, Tag, TagEnd};

use crate::model_description::ModelDescription;
use crate::{variable_row, HEADERS};

/// The markdown the page is made of besides modelDescription.xml; a missing part is None.
#[derive(Clone, Debug, Default)]
pub struct DocSources {
    /// The README's section on the time-step monitor (its formulas).
    pub monitor: Option<String>,
    /// The summary of docs/accuracy.md (what the defaults buy, which thresholds to pick).
    pub thresholds: Option<String>,
    /// docs/scenes.md, the scene-file reference.
    pub scenes: Option<String>,
}

impl DocSources {
    /// Read the parts from the repository at `root`.
    pub fn read(root: &Path) -> DocSources {
        let read = |p: &str| std::fs::read_to_string(root.join(p)).ok();
        let readme = read("README.md").unwrap_or_default();
        let accuracy = read("docs/accuracy.md").unwrap_or_default();
        DocSources {
            monitor: section(&readme, |level, t| level == 2 && t.to_ascii_lowercase().contains("monitor")),
            thresholds: section(&accuracy, |level, t| level == 2 && t.eq_ignore_ascii_case("in short")),
            scenes: read("docs/scenes.md").filter(|s| !s.trim().is_empty()),
        }
    }

    /// The names of the parts that are missing (empty: all there).
    pub fn missing(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.monitor.is_none() {
            v.push("the README's time-step monitor section");
        }
        if self.thresholds.is_none() {
            v.push("docs/accuracy.md's \"In short\" section");
        }
        if self.scenes.is_none() {
            v.push("docs/scenes.md");
        }
        v
    }
}

/// ATX heading level and title of a markdown line, if it is one.
fn heading(line: &str) -> Option<(usize, &str)> {
    let hashes = line.bytes().take_while(|&b| b == b'#').count();
    if (1..=6).contains(&hashes) && line[hashes..].starts_with(' ') {
        Some((hashes, line[hashes..].trim()))
    } else {
        None
    }
}

/// The lines of a markdown text, each with whether it is outside every fenced code block.
fn lines_with_fences(text: &str) -> Vec<(&str, bool)> {
    let mut fence: Option<&str> = None;
    text.lines()
        .map(|l| {
            let t = l.trim_start();
            let marker = if t.starts_with("```") {
                Some("```")
            } else if t.starts_with("~~~") {
                Some("~~~")
            } else {
                None
            };
            match (fence, marker) {
                (None, Some(m)) => {
                    fence = Some(m);
                    (l, false)
                }
                (Some(f), Some(m)) if f == m => {
                    fence = None;
                    (l, false)
                }
                (Some(_), _) => (l, false),
                (None, None) => (l, true),
            }
        })
        .collect()
}

/// The first section whose heading (level, title) satisfies `pick`: its heading and everything up
/// to the next heading of the same or a higher level (headings inside code blocks do not count).
pub fn section(text: &str, pick: impl Fn(usize, &str) -> bool) -> Option<String> {
    let lines = lines_with_fences(text);
    let start = lines.iter().position(|(l, out)| *out && heading(l).is_some_and(|(k, t)| pick(k, t)))?;
    let level = heading(lines[start].0).unwrap().0;
    let end = lines[start + 1..]
        .iter()
        .position(|(l, out)| *out && heading(l).is_some_and(|(k, _)| k <= level))
        .map(|k| start + 1 + k)
        .unwrap_or(lines.len());
    let s: Vec<&str> = lines[start..end].iter().map(|(l, _)| *l).collect();
    Some(s.join("\n").trim_end().to_string() + "\n")
}

/// `text` with its headings moved so that the highest is at `level` (code blocks untouched).
pub fn shift_headings(text: &str, level: usize) -> String {
    let lines = lines_with_fences(text);
    let top = lines.iter().filter(|(_, out)| *out).filter_map(|(l, _)| heading(l).map(|(k, _)| k)).min().unwrap_or(level);
    let mut out = String::new();
    for (l, outside) in lines {
        match heading(l).filter(|_| outside) {
            Some((k, t)) => {
                let n = (k + level).saturating_sub(top).clamp(1, 6);
                let _ = writeln!(out, "{} {t}", "#".repeat(n));
            }
            None => {
                out.push_str(l);
                out.push('\n');
            }
        }
    }
    out
}

/// Backslash-escape every ASCII punctuation character (CommonMark allows it for all of them), so
/// text from modelDescription.xml is shown literally, inside or outside a table.
pub fn escape_markdown(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_ascii_punctuation() {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// Inline code whose content may hold backticks or pipes (a table cell).
fn code_span(s: &str) -> String {
    // Inside a table the pipe must be escaped even in code; backticks are not expected in names.
    format!("`{}`", s.replace('|', "\\|"))
}

/// The page as markdown (rendered by `render_html`).
pub fn documentation_markdown(md: &ModelDescription, src: &DocSources) -> String {
    let id = &md.co_simulation.model_identifier;
    let e = escape_markdown;
    let mut m = String::new();
    let _ = writeln!(m, "# {}\n", e(&md.model_name));
    if let Some(d) = &md.description {
        let _ = writeln!(m, "{}\n", e(d));
    }
    let _ = writeln!(
        m,
        "FMI {} Co-Simulation FMU, model identifier {}, version {}, GUID {}.\n",
        e(&md.fmi_version),
        code_span(id),
        e(md.version.as_deref().unwrap_or("?")),
        code_span(&md.guid)
    );
    if let Some(de) = &md.default_experiment {
        let f = |v: Option<f64>| v.map(|v| format!("{v}")).unwrap_or_else(|| "-".into());
        let _ = writeln!(m, "Default experiment: start {} s, stop {} s, step {} s.\n", f(de.start_time), f(de.stop_time), f(de.step_size));
    }
    let _ = writeln!(m, "Contents: [Use from Python](#use-from-python-fmpy), [Variables](#variables), [Log categories](#log-categories), [Capabilities](#capabilities){}{}{}.\n",
        if src.monitor.is_some() { ", [The time-step monitor](#the-time-step-monitor)" } else { "" },
        if src.thresholds.is_some() { ", [Choosing the thresholds](#choosing-the-thresholds)" } else { "" },
        if src.scenes.is_some() { ", [Scene files](#scene-files)" } else { "" });
    let _ = writeln!(
        m,
        "## Use from Python (fmpy)\n\n```python\nfrom fmpy import simulate_fmu\n\
         res = simulate_fmu('{id}.fmu', start_values={{'scene': 'bed', 'dt': 1e-5}},\n\
         \x20                  output=['fraction_rayleigh', 'fraction_hertz', 'skin_ratio', 'violation'])\n\
         print(res['time'][-1], res['fraction_rayleigh'][-1], res['violation'][-1])\n```\n"
    );
    m.push_str(
        "Each `fmi2DoStep(t, h)` takes the smallest number n of equal DEM steps with h/n <= `dt` (1 + 1e-12), the \
         tolerance absorbing rounding noise in h; each step is `dt` itself when h is n `dt` up to that noise, else h/n. \
         A time-step violation (with `warn = true`) makes fmi2DoStep return fmi2Warning and log the numbers; with \
         `error = true` it returns fmi2Error. Built-in scenes are read from `resources/scenes/` (copies are embedded in \
         the binary). At fmi2Terminate the FMU logs one summary line (category logEvents): DEM steps, wall time, steps \
         per second, the extremes of the ratios, violations and retries.\n\n",
    );
    m.push_str("## Variables\n\n");
    let _ = writeln!(m, "| {} |", HEADERS.join(" | "));
    let _ = writeln!(m, "|{}", "---|".repeat(HEADERS.len()));
    for v in &md.model_variables.variables {
        let cells: Vec<String> = variable_row(v)
            .iter()
            .enumerate()
            .map(|(k, c)| {
                if k == 0 {
                    code_span(c)
                } else if c.is_empty() {
                    String::new()
                } else {
                    e(c)
                }
            })
            .collect();
        let _ = writeln!(m, "| {} |", cells.join(" | "));
    }
    m.push('\n');
    if let Some(lc) = &md.log_categories {
        m.push_str("## Log categories\n\n| category | description |\n|---|---|\n");
        for c in &lc.categories {
            let _ = writeln!(m, "| {} | {} |", code_span(&c.name), e(c.description.as_deref().unwrap_or("")));
        }
        m.push_str("\nWarnings and errors are always logged; `loggingOn` and `fmi2SetDebugLogging` switch the other categories.\n\n");
    }
    let cs = &md.co_simulation;
    let flag = |b: Option<bool>| if b.unwrap_or(false) { "yes" } else { "no" };
    m.push_str("## Capabilities\n\n");
    for (what, b) in [
        ("variable communication step size", cs.can_handle_variable_communication_step_size),
        ("get/set FMU state", cs.can_get_and_set_fmu_state),
        ("serialize FMU state", cs.can_serialize_fmu_state),
        ("directional derivatives", cs.provides_directional_derivative),
        ("input interpolation", cs.can_interpolate_inputs),
        ("asynchronous steps", cs.can_run_asynchronuously),
    ] {
        let _ = writeln!(m, "- {what}: {}", flag(b));
    }
    m.push('\n');
    if let Some(s) = &src.monitor {
        // The section's own heading stays (the README names it); the anchor above expects
        // "The time-step monitor", so it is given that heading here whatever the README calls it.
        let body = s.split_once('\n').map(|(_, b)| b).unwrap_or("");
        let _ = writeln!(m, "## The time-step monitor\n\n{}", shift_headings(body, 3));
    }
    if let Some(s) = &src.thresholds {
        let body = s.split_once('\n').map(|(_, b)| b).unwrap_or("");
        let _ = writeln!(
            m,
            "## Choosing the thresholds\n\nFrom the project's accuracy study (sweeps of dt against exact solutions and stress runs).\n\n{}",
            shift_headings(body, 3)
        );
    }
    if let Some(s) = &src.scenes {
        m.push_str(&shift_headings(s, 2));
        m.push('\n');
    }
    m
}

/// GitHub's heading ids: lower case, spaces to '-', other punctuation but '-' and '_' dropped.
pub fn slug(text: &str) -> String {
    text.chars()
        .filter_map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' {
                Some(c.to_lowercase().collect::<String>())
            } else if c == ' ' {
                Some("-".into())
            } else {
                None
            }
        })
        .collect()
}

fn is_relative(url: &str) -> bool {
    !(url.starts_with('#') || url.contains("://") || url.starts_with("mailto:"))
}

/// Markdown to an HTML fragment: tables on; heading ids; relative links and images out.
pub fn markdown_to_html(markdown: &str) -> String {
    let events: Vec<Event> = Parser::new_ext(markdown, Options::ENABLE_TABLES | Options::ENABLE_STRIKETHROUGH).collect();
    let mut out: Vec<Event> = Vec::with_capacity(events.len());
    let mut used = std::collections::HashMap::<String, usize>::new();
    let mut link_depth: Vec<bool> = Vec::new();
    let mut in_image = 0usize;
    for (k, ev) in events.iter().enumerate() {
        match ev {
            Event::Start(Tag::Heading { level, id: None, classes, attrs }) => {
                let mut text = String::new();
                for e in &events[k + 1..] {
                    match e {
                        Event::End(TagEnd::Heading(_)) => break,
                        Event::Text(t) | Event::Code(t) => text.push_str(t),
                        _ => {}
                    }
                }
                let base = slug(&text);
                let n = used.entry(base.clone()).or_insert(0);
                let id = if *n == 0 { base.clone() } else { format!("{base}-{n}") };
                *n += 1;
                out.push(Event::Start(Tag::Heading {
                    level: *level,
                    id: Some(CowStr::from(id)),
                    classes: classes.clone(),
                    attrs: attrs.clone(),
                }));
            }
            Event::Start(Tag::Link { dest_url, .. }) => {
                let drop = is_relative(dest_url);
                link_depth.push(drop);
                if !drop {
                    out.push(ev.clone());
                }
            }
            Event::End(TagEnd::Link) => {
                if !link_depth.pop().unwrap_or(false) {
                    out.push(ev.clone());
                }
            }
            Event::Start(Tag::Image { dest_url, .. }) if is_relative(dest_url) || in_image > 0 => in_image += 1,
            Event::End(TagEnd::Image) if in_image > 0 => in_image -= 1,
            _ if in_image > 0 => {}
            _ => out.push(ev.clone()),
        }
    }
    let mut html = String::new();
    pulldown_cmark::html::push_html(&mut html, out.into_iter());
    html
}

const STYLE: &str = "body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em;line-height:1.4}\
table{border-collapse:collapse;margin:.5em 0;display:block;overflow-x:auto}\
td,th{border:1px solid #bbb;padding:.2em .5em;vertical-align:top}th{background:#eee;text-align:left}\
code{background:#f3f3f3;padding:0 .15em}pre{background:#f6f6f6;padding:.5em;white-space:pre-wrap}pre code{padding:0}\
h2{border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}";

/// The whole page.
pub fn documentation_html(md: &ModelDescription, src: &DocSources) -> String {
    let body = markdown_to_html(&documentation_markdown(md, src));
    let title = md.model_name.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{title}</title>\n\
         <style>{STYLE}</style>\n</head>\n<body>\n{body}</body>\n</html>\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_end_at_the_next_heading_of_their_level_outside_code() {
        let t = "# A\nx\n## B\n```toml\n# not a heading\n## nor this\n```\n### B1\ny\n## C\nz\n";
        let b = section(t, |_, h| h == "B").unwrap();
        assert!(b.starts_with("## B\n") && b.contains("## nor this") && b.contains("### B1") && !b.contains("## C"), "{b}");
        assert_eq!(section(t, |_, h| h == "C").unwrap(), "## C\nz\n");
        assert!(section(t, |_, h| h == "D").is_none());
        assert!(section(t, |k, h| k == 2 && h == "A").is_none());
    }

    #[test]
    fn headings_shift_to_the_given_level() {
        let t = "## S\n### T\n```\n## code\n```\n";
        assert_eq!(shift_headings(t, 3), "### S\n#### T\n```\n## code\n```\n");
        assert_eq!(shift_headings("# S\n## T\n", 2), "## S\n### T\n");
    }

    #[test]
    fn markdown_renders_tables_code_and_ids_and_drops_repository_links() {
        let h = markdown_to_html(
            "## Scene files\n\n| a | b |\n|---|---|\n| 1 | `x` |\n\n```toml\nk = 1\n```\n\nSee [the docs](docs/a.md), [web](https://e.org) and [here](#scene-files).\n\n![plot](docs/p.png)\n",
        );
        assert!(h.contains("<h2 id=\"scene-files\">Scene files</h2>"), "{h}");
        assert!(h.contains("<table>") && h.contains("<td><code>x</code></td>"), "{h}");
        assert!(h.contains("<pre><code class=\"language-toml\">k = 1\n</code></pre>"), "{h}");
        assert!(h.contains("See the docs, <a href=\"https://e.org\">web</a> and <a href=\"#scene-files\">here</a>."), "{h}");
        assert!(!h.contains("<img") && !h.contains("docs/"), "{h}");
    }

    #[test]
    fn escaped_text_is_shown_literally() {
        let h = markdown_to_html(&format!("| h |\n|---|\n| {} |\n", escape_markdown("a | b <c> *d* `e` [f](g) & h_i_")));
        assert!(h.contains("<td>a | b &lt;c&gt; *d* `e` [f](g) &amp; h_i_</td>"), "{h}");
    }

    /// The page's text as a reader sees it outside code blocks (`<pre><code>`, as rendered from
    /// fenced blocks; a bare `<pre>` stays in): tags removed, entities decoded.
    fn visible_text_outside_code(html: &str) -> String {
        let mut s = html.to_string();
        while let Some(a) = s.find("<pre><code") {
            let b = s[a..].find("</pre>").map(|k| a + k + 6).unwrap_or(s.len());
            s.replace_range(a..b, "\n");
        }
        let mut out = String::new();
        let mut in_tag = false;
        for c in s.chars() {
            match c {
                '<' => in_tag = true,
                '>' if in_tag => in_tag = false,
                _ if !in_tag => out.push(c),
                _ => {}
            }
        }
        out.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&amp;", "&")
    }

    #[test]
    fn documentation_page_is_html_with_every_part_and_no_markdown_left() {
        let root = crate::workspace_root();
        let (_, md) = crate::read_model_description(&root).unwrap();
        let src = DocSources::read(&root);
        assert!(src.missing().is_empty(), "missing parts of the documentation page: {:?}", src.missing());
        let html = documentation_html(&md, &src);
        for id in ["variables", "log-categories", "the-time-step-monitor", "choosing-the-thresholds", "scene-files"] {
            assert!(html.contains(&format!("<h2 id=\"{id}\">")), "no section {id}");
        }
        // One table row per variable in the variable table.
        let vars = html.split("<h2 id=\"variables\">").nth(1).unwrap().split("</table>").next().unwrap();
        assert_eq!(vars.matches("<tr>").count(), 1 + md.model_variables.variables.len());
        // The monitor's formulas, the threshold tables, the scene reference with its TOML example.
        assert!(html.contains("fraction_rayleigh") && html.contains("t_r") && html.contains("dt_limit"));
        let thresholds = html.split("<h2 id=\"choosing-the-thresholds\">").nth(1).unwrap().split("<h2 ").next().unwrap();
        assert!(thresholds.matches("<table>").count() >= 1, "{thresholds}");
        let scenes = html.split("<h2 id=\"scene-files\">").nth(1).unwrap();
        assert!(
            scenes.contains("<pre><code class=\"language-toml\">")
                && scenes.contains("[[particles]]")
                && scenes.matches("<table>").count() >= 5
        );
        // Nothing left as raw markdown: no table rules, no heading markers, no emphasis stars.
        let text = visible_text_outside_code(&html);
        assert!(!text.contains("|---") && !text.contains("---|"), "a markdown table rule is left in the page");
        for line in text.lines() {
            let t = line.trim_start();
            assert!(!t.starts_with("# ") && !t.starts_with("## ") && !t.starts_with("### "), "a heading marker is left: {line}");
            assert!(!t.starts_with("| ") && !t.contains("**"), "raw markdown is left: {line}");
        }
        assert!(!text.contains("](") && !text.contains("<!--"), "unrendered markdown link or comment in the page");
    }

    #[test]
    fn slugs_are_githubs() {
        assert_eq!(slug("Use from Python (fmpy)"), "use-from-python-fmpy");
        assert_eq!(slug("Data files (`write_data`, atom style granular)"), "data-files-write_data-atom-style-granular");
        assert_eq!(slug("Which scene: the scene parameter"), "which-scene-the-scene-parameter");
    }
}
