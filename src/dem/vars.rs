//! LAMMPS/LIGGGHTS input-script variables: definition semantics, `$x` / `${name}` / `$(expr)`
//! substitution and the constant part of equal-style formulas.
//!
//! Mirrors the engines (checked against LIGGGHTS 3.8.0 and LAMMPS 29 Sep 2021): `index`-like
//! styles keep their first definition (so a `-var` on the command line wins), `equal`,
//! `string` and `internal` are redefined in order; `${name}` of an equal-style variable is its
//! value printed with `%.15g`, `$(expr)` with `%.20g`, and `v_name` inside a formula also reads
//! the `%.15g` value; unary minus binds tighter than `^`, and `^` is left-associative.
//! Text inside quotes is not substituted. Formulas that use thermo keywords, computes, fixes,
//! group or atom values are not constants: evaluating them is an error that names the term.

use std::collections::BTreeMap;

/// One defined variable.
#[derive(Debug, Clone, PartialEq)]
pub enum Var {
    /// `index`, `loop`, `world`, `universe`, `uloop` (the current = first string) or a
    /// `-var` override: a string, never redefined.
    Index(String),
    /// `string`: a string, redefined by a later definition.
    Str(String),
    /// `equal` (and `internal`, whose value is a number): a formula, evaluated when used.
    Equal(String),
    /// Any other style (`getenv`, `format`, `atom`, `file`, `python`...): its value is not
    /// known from the deck.
    Opaque(String),
}

/// The variables defined so far, in deck order.
#[derive(Debug, Clone, Default)]
pub struct Vars {
    map: BTreeMap<String, Var>,
}

/// Format like C's `%.{prec}g` (shortest of fixed or exponent form, trailing zeros removed).
pub fn fmt_g(v: f64, prec: usize) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return if v.is_sign_negative() { "-0" } else { "0" }.into();
    }
    let p = prec.max(1);
    let e_form = format!("{:.*e}", p - 1, v);
    let (mant, exp) = e_form.split_once('e').unwrap_or((&e_form, "0"));
    let x: i32 = exp.parse().unwrap_or(0);
    let strip = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if x < -4 || x >= p as i32 {
        let sign = if x < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", strip(mant), x.abs())
    } else {
        let decimals = (p as i32 - 1 - x).max(0) as usize;
        strip(&format!("{:.*}", decimals, v))
    }
}

/// Round to what `%.{prec}g` prints, as the engines do when a value passes through text.
fn round_g(v: f64, prec: usize) -> f64 {
    fmt_g(v, prec).parse().unwrap_or(v)
}

impl Vars {
    /// Pre-define `-var NAME VALUE` overrides (index style, as the engines do).
    pub fn with_overrides(overrides: &BTreeMap<String, String>) -> Vars {
        let mut v = Vars::default();
        for (k, val) in overrides {
            v.map.insert(k.clone(), Var::Index(val.clone()));
        }
        v
    }

    /// The variable called `name`.
    pub fn get(&self, name: &str) -> Option<&Var> {
        self.map.get(name)
    }

    /// Apply a `variable NAME STYLE ARGS...` command (words after substitution). Returns the
    /// text now held by the variable when it is one the deck's `variables` map records.
    pub fn define(&mut self, words: &[String]) -> Option<(String, String)> {
        let name = words.get(1)?.clone();
        let style = words.get(2)?.as_str();
        let args = words.get(3..).unwrap_or_default();
        match style {
            "delete" => {
                self.map.remove(&name);
                None
            }
            "index" | "loop" | "world" | "universe" | "uloop" => {
                if !self.map.contains_key(&name) {
                    let first = match style {
                        // loop N [pad] / loop N1 N2 [pad]: the first value is the lower bound.
                        "loop" | "uloop" if args.len() >= 2 && args[1] != "pad" => args[0].clone(),
                        "loop" | "uloop" => "1".into(),
                        _ => args.first().cloned().unwrap_or_default(),
                    };
                    self.map.insert(name.clone(), Var::Index(first));
                }
                match self.map.get(&name) {
                    Some(Var::Index(s)) => Some((name, s.clone())),
                    _ => None,
                }
            }
            "string" => {
                let s = args.join(" ");
                self.map.insert(name.clone(), Var::Str(s.clone()));
                Some((name, s))
            }
            "equal" | "internal" => {
                let s = args.join(" ");
                self.map.insert(name.clone(), Var::Equal(s.clone()));
                Some((name, s))
            }
            _ => {
                self.map.insert(name, Var::Opaque(style.to_string()));
                None
            }
        }
    }

    /// Text substituted for `${name}` / `$x`.
    pub fn value_text(&self, name: &str) -> Result<String, String> {
        match self.map.get(name) {
            None => Err(format!("variable '{name}' is not defined")),
            Some(Var::Index(s)) | Some(Var::Str(s)) => Ok(s.clone()),
            Some(Var::Equal(f)) => {
                self.eval_var(name, f, 0, 0)
                    .map(|v| fmt_g(v, 15))
                    .map_err(|e| {
                        format!(
                            "variable '{name}' ({}) could not be evaluated: {e}",
                            clip(f)
                        )
                    })
            }
            Some(Var::Opaque(style)) => Err(format!(
                "variable '{name}' ({style} style) could not be evaluated: its value is only \
                 known to the engine at run time"
            )),
        }
    }

    /// `nest`: the nesting of the formula that refers to this variable (the bound on
    /// nesting covers the chain of variables too).
    fn eval_var(
        &self,
        name: &str,
        formula: &str,
        depth: usize,
        nest: usize,
    ) -> Result<f64, String> {
        if depth > 32 {
            return Err(format!("variable '{name}' refers to itself"));
        }
        Parser {
            s: formula.as_bytes(),
            i: 0,
            vars: self,
            depth,
            nest,
        }
        .run()
    }

    /// Evaluate an equal-style formula (`$(expr)` or a variable's), constants only.
    pub fn eval(&self, formula: &str) -> Result<f64, String> {
        self.eval_var("", formula, 0, 0)
    }

    /// Substitute `$x`, `${name}` and `$(expr)` outside quotes in one command line, as the
    /// engine does before running it. A reference that cannot be substituted is left as written
    /// and its reason is returned, keyed by the reference text.
    pub fn substitute(&self, line: &str) -> (String, Vec<(String, String)>) {
        let b: Vec<char> = line.chars().collect();
        let mut out = String::with_capacity(line.len());
        let mut failed = Vec::new();
        let mut quote: Option<&str> = None;
        let mut i = 0;
        while i < b.len() {
            let rest_starts = |s: &str| b[i..].iter().take(s.len()).copied().eq(s.chars());
            if let Some(q) = quote {
                if rest_starts(q) {
                    quote = None;
                    out.push_str(q);
                    i += q.len();
                } else {
                    out.push(b[i]);
                    i += 1;
                }
                continue;
            }
            if rest_starts("\"\"\"") {
                quote = Some("\"\"\"");
                out.push_str("\"\"\"");
                i += 3;
                continue;
            }
            if b[i] == '"' || b[i] == '\'' {
                quote = Some(if b[i] == '"' { "\"" } else { "'" });
                out.push(b[i]);
                i += 1;
                continue;
            }
            if b[i] != '$' || i + 1 >= b.len() {
                out.push(b[i]);
                i += 1;
                continue;
            }
            let (close, open) = match b[i + 1] {
                '{' => ('}', true),
                '(' => (')', true),
                _ => (' ', false),
            };
            let (reference, body, end) = if open {
                // Parentheses nest inside $( ... ).
                let mut depth = 0usize;
                let mut j = i + 1;
                let mut end = None;
                while j < b.len() {
                    if b[j] == b[i + 1] {
                        depth += 1;
                    } else if b[j] == close {
                        depth -= 1;
                        if depth == 0 {
                            end = Some(j);
                            break;
                        }
                    }
                    j += 1;
                }
                let Some(end) = end else {
                    out.extend(&b[i..]);
                    failed.push((
                        b[i..].iter().collect(),
                        format!("unterminated '${}'", b[i + 1]),
                    ));
                    break;
                };
                (
                    b[i..=end].iter().collect::<String>(),
                    b[i + 2..end].iter().collect::<String>(),
                    end + 1,
                )
            } else {
                let c = b[i + 1].to_string();
                (format!("${c}"), c, i + 2)
            };
            let value = if b[i + 1] == '(' {
                // $(expr) or $(expr:format).
                let (expr, fmt) = match body.rsplit_once(':') {
                    Some((e, f)) if f.starts_with('%') => (e, Some(f)),
                    _ => (body.as_str(), None),
                };
                self.eval(expr)
                    .map(|v| format_c(v, fmt))
                    .map_err(|e| format!("'{}' could not be evaluated: {e}", clip(&reference)))
            } else {
                self.value_text(&body)
            };
            match value {
                Ok(v) => out.push_str(&v),
                Err(e) => {
                    out.push_str(&reference);
                    failed.push((reference.clone(), e));
                }
            }
            i = end;
        }
        (out, failed)
    }
}

/// `$(expr:%fmt)` formats: %.Nf, %.Ne, %.Ng (and %d); the default is `%.20g`.
fn format_c(v: f64, fmt: Option<&str>) -> String {
    let Some(f) = fmt else {
        return fmt_g(v, 20);
    };
    let kind = f.chars().last().unwrap_or('g');
    let prec: usize = f
        .trim_start_matches('%')
        .split_once('.')
        .and_then(|(_, p)| p[..p.len().saturating_sub(1)].parse().ok())
        .unwrap_or(6);
    match kind {
        'f' => format!("{v:.prec$}"),
        'e' => format!("{v:.prec$e}"),
        'd' | 'i' => format!("{}", v as i64),
        _ => fmt_g(v, prec),
    }
}

/// A formula as an error message quotes it: at most 60 characters.
fn clip(f: &str) -> String {
    match f.char_indices().nth(60) {
        Some((i, _)) => format!("{}...", &f[..i]),
        None => f.to_string(),
    }
}

/// Recursive-descent evaluator with the engines' precedence (low to high):
/// `||`, `&&`, `== !=`, `< <= > >=`, `+ -`, `* / %`, `^`, unary `- !`.
struct Parser<'a> {
    s: &'a [u8],
    i: usize,
    vars: &'a Vars,
    depth: usize,
    /// Current nesting of the recursive descent.
    nest: usize,
}

/// Deepest nesting a formula may have (engine decks use a handful of levels).
const MAX_NESTING: usize = 200;

impl Parser<'_> {
    fn run(mut self) -> Result<f64, String> {
        let v = self.or()?;
        self.ws();
        if self.i < self.s.len() {
            return Err(format!(
                "unexpected '{}'",
                clip(&String::from_utf8_lossy(&self.s[self.i..]))
            ));
        }
        if !v.is_finite() {
            return Err("the result is not finite".into());
        }
        Ok(v)
    }

    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }

    fn eat(&mut self, op: &str) -> bool {
        self.ws();
        if self.s[self.i..].starts_with(op.as_bytes()) {
            self.i += op.len();
            true
        } else {
            false
        }
    }

    fn or(&mut self) -> Result<f64, String> {
        let mut a = self.and()?;
        while self.eat("||") {
            let b = self.and()?;
            a = f64::from(a != 0.0 || b != 0.0);
        }
        Ok(a)
    }

    fn and(&mut self) -> Result<f64, String> {
        let mut a = self.eq()?;
        while self.eat("&&") {
            let b = self.eq()?;
            a = f64::from(a != 0.0 && b != 0.0);
        }
        Ok(a)
    }

    fn eq(&mut self) -> Result<f64, String> {
        let mut a = self.rel()?;
        loop {
            if self.eat("==") {
                a = f64::from(a == self.rel()?);
            } else if self.eat("!=") {
                a = f64::from(a != self.rel()?);
            } else {
                return Ok(a);
            }
        }
    }

    fn rel(&mut self) -> Result<f64, String> {
        let mut a = self.add()?;
        loop {
            if self.eat("<=") {
                a = f64::from(a <= self.add()?);
            } else if self.eat(">=") {
                a = f64::from(a >= self.add()?);
            } else if self.eat("<") {
                a = f64::from(a < self.add()?);
            } else if self.eat(">") {
                a = f64::from(a > self.add()?);
            } else {
                return Ok(a);
            }
        }
    }

    fn add(&mut self) -> Result<f64, String> {
        let mut a = self.mul()?;
        loop {
            if self.eat("+") {
                a += self.mul()?;
            } else if self.eat("-") {
                a -= self.mul()?;
            } else {
                return Ok(a);
            }
        }
    }

    fn mul(&mut self) -> Result<f64, String> {
        let mut a = self.pow()?;
        loop {
            if self.eat("*") {
                a *= self.pow()?;
            } else if self.eat("/") {
                let b = self.pow()?;
                if b == 0.0 {
                    return Err("division by zero".into());
                }
                a /= b;
            } else if self.eat("%") {
                let b = self.pow()?;
                if b == 0.0 {
                    return Err("modulo by zero".into());
                }
                a %= b;
            } else {
                return Ok(a);
            }
        }
    }

    fn pow(&mut self) -> Result<f64, String> {
        let mut a = self.unary()?;
        while self.eat("^") {
            a = a.powf(self.unary()?);
        }
        Ok(a)
    }

    /// Every nesting level (parentheses, unary operators, function arguments) passes here:
    /// the bound keeps a hostile formula from overflowing the stack.
    fn unary(&mut self) -> Result<f64, String> {
        self.nest += 1;
        let r = if self.nest > MAX_NESTING {
            Err(format!("nested deeper than {MAX_NESTING} levels"))
        } else {
            self.unary_inner()
        };
        self.nest -= 1;
        r
    }

    fn unary_inner(&mut self) -> Result<f64, String> {
        if self.eat("-") {
            return Ok(-self.unary()?);
        }
        if self.eat("!") {
            return Ok(f64::from(self.unary()? == 0.0));
        }
        self.primary()
    }

    fn number(&mut self) -> Option<f64> {
        let start = self.i;
        let s = self.s;
        let mut j = self.i;
        while j < s.len() && (s[j].is_ascii_digit() || s[j] == b'.') {
            j += 1;
        }
        if j == start {
            return None;
        }
        if j < s.len() && (s[j] == b'e' || s[j] == b'E') {
            let mut k = j + 1;
            if k < s.len() && (s[k] == b'+' || s[k] == b'-') {
                k += 1;
            }
            if k < s.len() && s[k].is_ascii_digit() {
                while k < s.len() && s[k].is_ascii_digit() {
                    k += 1;
                }
                j = k;
            }
        }
        let v = std::str::from_utf8(&s[start..j]).ok()?.parse().ok()?;
        self.i = j;
        Some(v)
    }

    fn args(&mut self) -> Result<Vec<f64>, String> {
        let mut out = vec![self.or()?];
        while self.eat(",") {
            out.push(self.or()?);
        }
        if !self.eat(")") {
            return Err("missing ')'".into());
        }
        Ok(out)
    }

    fn primary(&mut self) -> Result<f64, String> {
        self.ws();
        if self.i >= self.s.len() {
            return Err("formula ends early".into());
        }
        if self.eat("(") {
            let v = self.or()?;
            if !self.eat(")") {
                return Err("missing ')'".into());
            }
            return Ok(v);
        }
        if let Some(v) = self.number() {
            return Ok(v);
        }
        let start = self.i;
        while self.i < self.s.len()
            && (self.s[self.i].is_ascii_alphanumeric() || self.s[self.i] == b'_')
        {
            self.i += 1;
        }
        let word = String::from_utf8_lossy(&self.s[start..self.i]).to_string();
        if word.is_empty() {
            return Err(format!(
                "unexpected '{}'",
                clip(&String::from_utf8_lossy(&self.s[self.i..]))
            ));
        }
        if let Some(name) = word.strip_prefix("v_") {
            let v = match self.vars.get(name) {
                None => return Err(format!("variable '{name}' is not defined")),
                Some(Var::Equal(f)) => self
                    .vars
                    .eval_var(name, f, self.depth + 1, self.nest)
                    .map_err(|e| format!("v_{name} ({}): {e}", clip(f)))?,
                Some(Var::Index(s)) | Some(Var::Str(s)) => self
                    .vars
                    .eval_var(name, s, self.depth + 1, self.nest)
                    .map_err(|e| format!("v_{name} ('{s}'): {e}"))?,
                Some(Var::Opaque(style)) => {
                    return Err(format!(
                        "v_{name} is a {style}-style variable, not a constant"
                    ))
                }
            };
            // The engines read v_name through its %.15g text.
            return Ok(round_g(v, 15));
        }
        let call = self.eat("(");
        if call {
            let f1 = |f: fn(f64) -> f64, a: &[f64]| -> Result<f64, String> {
                match a {
                    [x] => Ok(f(*x)),
                    _ => Err(format!("{word}() takes one argument")),
                }
            };
            let constant_fn = matches!(
                word.as_str(),
                "sqrt"
                    | "exp"
                    | "ln"
                    | "log"
                    | "abs"
                    | "sin"
                    | "cos"
                    | "tan"
                    | "asin"
                    | "acos"
                    | "atan"
                    | "atan2"
                    | "ceil"
                    | "floor"
                    | "round"
            );
            if !constant_fn {
                return Err(format!(
                    "'{word}(...)' is not a constant (a group, atom or run-time function)"
                ));
            }
            let a = self.args()?;
            return match word.as_str() {
                "sqrt" => f1(f64::sqrt, &a),
                "exp" => f1(f64::exp, &a),
                "ln" => f1(f64::ln, &a),
                "log" => f1(f64::log10, &a),
                "abs" => f1(f64::abs, &a),
                "sin" => f1(f64::sin, &a),
                "cos" => f1(f64::cos, &a),
                "tan" => f1(f64::tan, &a),
                "asin" => f1(f64::asin, &a),
                "acos" => f1(f64::acos, &a),
                "atan" => f1(f64::atan, &a),
                "ceil" => f1(f64::ceil, &a),
                "floor" => f1(f64::floor, &a),
                "round" => f1(f64::round, &a),
                _ => match a.as_slice() {
                    [y, x] => Ok(y.atan2(*x)),
                    _ => Err("atan2() takes two arguments".into()),
                },
            };
        }
        match word.as_str() {
            "PI" => Ok(std::f64::consts::PI),
            "on" | "true" | "yes" => Ok(1.0),
            "off" | "false" | "no" => Ok(0.0),
            w if w.starts_with("c_") || w.starts_with("f_") => Err(format!(
                "'{w}' is a {} value, known only during the run, not a constant",
                if w.starts_with("c_") {
                    "compute"
                } else {
                    "fix"
                }
            )),
            w => Err(format!(
                "'{w}' is a thermo keyword or atom value, known only during the run, not a \
                 constant"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(lines: &[&str]) -> Vars {
        let mut v = Vars::default();
        for l in lines {
            let (s, _) = v.substitute(l);
            let w: Vec<String> = s.split_whitespace().map(String::from).collect();
            v.define(&w);
        }
        v
    }

    /// Values printed by LAMMPS 29 Sep 2021 and LIGGGHTS 3.8.0 for the same definitions
    /// (`print "A ${a} ${b} ${d} $x ${s} ${e} $(1e-6/3) $(v_d)"`).
    #[test]
    fn engine_semantics() {
        let v = vars(&[
            "variable a equal -2^2",
            "variable b equal 2^3^2",
            "variable d equal 1e-6/3",
            "variable x index 5",
            "variable x index 6",
            "variable s string 7",
            "variable s string 8",
            "variable e equal 1",
            "variable e equal 2",
        ]);
        let (s, failed) =
            v.substitute("print \"${a}\" ${a} ${b} ${d} $x ${s} ${e} $(1e-6/3) $(v_d)");
        assert!(failed.is_empty());
        assert_eq!(
            s,
            "print \"${a}\" 4 64 3.33333333333333e-07 5 8 2 3.333333333333333006e-07 \
             3.3333333333333298297e-07"
        );
    }

    #[test]
    fn functions_and_failures() {
        let v = vars(&["variable r equal sqrt(4)+exp(0)+ln(1)+log(100)+abs(-1)+cos(0)+PI"]);
        assert_eq!(
            v.value_text("r").unwrap(),
            fmt_g(2.0 + 1.0 + 0.0 + 2.0 + 1.0 + 1.0 + std::f64::consts::PI, 15)
        );
        let v = vars(&["variable h equal lx/2", "variable p equal c_p[1]"]);
        let e = v.value_text("h").unwrap_err();
        assert!(e.contains("'h'") && e.contains("'lx'"), "{e}");
        assert!(v.value_text("p").unwrap_err().contains("c_p"));
        assert!(v.value_text("zz").unwrap_err().contains("not defined"));
        // Nesting beyond the bound is an error, not a stack overflow (200,000 levels).
        let deep = format!(
            "variable d equal {}1{}",
            "(".repeat(200_000),
            ")".repeat(200_000)
        );
        let e = vars(&[&deep]).value_text("d").unwrap_err();
        assert!(e.contains("nested deeper than"), "{e}");
        let ok = format!("variable d equal {}1{}", "(".repeat(50), ")".repeat(50));
        assert_eq!(vars(&[&ok]).value_text("d").unwrap(), "1");
    }

    #[test]
    fn fmt_g_matches_c() {
        for (v, p, s) in [
            (5e-7, 15, "5e-07"),
            (0.0016, 15, "0.0016"),
            (2500.0, 15, "2500"),
            (1e20, 15, "1e+20"),
            (0.0016, 20, "0.0016000000000000000767"),
            (123456.0, 3, "1.23e+05"),
        ] {
            assert_eq!(fmt_g(v, p), s);
        }
    }
}
