//! A small expression language for initial fields in case files:
//! numbers, the variables `x`, `y` (m), the constant `pi`, + − * / ^,
//! parentheses, and sin, cos, tan, exp, sqrt, abs, tanh, cosh, sinh, and
//! step (Heaviside: 1 for a positive argument, else 0).
//! Parsed once (recursive descent) into a tree, evaluated per particle.

#[derive(Clone, Debug)]
pub enum Expr {
    Num(f64),
    X,
    Y,
    Neg(Box<Expr>),
    Bin(char, Box<Expr>, Box<Expr>),
    Call(fn(f64) -> f64, Box<Expr>),
}

impl Expr {
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        match self {
            Expr::Num(v) => *v,
            Expr::X => x,
            Expr::Y => y,
            Expr::Neg(e) => -e.eval(x, y),
            Expr::Call(f, e) => f(e.eval(x, y)),
            Expr::Bin(op, a, b) => {
                let (a, b) = (a.eval(x, y), b.eval(x, y));
                match op {
                    '+' => a + b,
                    '-' => a - b,
                    '*' => a * b,
                    '/' => a / b,
                    _ => a.powf(b),
                }
            }
        }
    }

    /// Parses `src`; the error says what was expected and where (character offset).
    pub fn parse(src: &str) -> Result<Expr, String> {
        let toks = lex(src)?;
        let mut p = Parser { toks, pos: 0 };
        let e = p.sum()?;
        if p.pos != p.toks.len() {
            return Err(format!("unexpected `{}` in expression `{src}`", p.toks[p.pos].text()));
        }
        Ok(e)
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Op(char),
}

impl Tok {
    fn text(&self) -> String {
        match self {
            Tok::Num(v) => v.to_string(),
            Tok::Ident(s) => s.clone(),
            Tok::Op(c) => c.to_string(),
        }
    }
}

fn lex(src: &str) -> Result<Vec<Tok>, String> {
    let mut out = Vec::new();
    let b: Vec<char> = src.chars().collect();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == '.') {
                i += 1;
            }
            if i < b.len() && (b[i] == 'e' || b[i] == 'E') {
                let save = i;
                i += 1;
                if i < b.len() && (b[i] == '+' || b[i] == '-') {
                    i += 1;
                }
                if i < b.len() && b[i].is_ascii_digit() {
                    while i < b.len() && b[i].is_ascii_digit() {
                        i += 1;
                    }
                } else {
                    i = save;
                }
            }
            let s: String = b[start..i].iter().collect();
            out.push(Tok::Num(s.parse().map_err(|_| format!("bad number `{s}` in expression `{src}`"))?));
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == '_') {
                i += 1;
            }
            out.push(Tok::Ident(b[start..i].iter().collect()));
        } else if "+-*/^()".contains(c) {
            out.push(Tok::Op(c));
            i += 1;
        } else {
            return Err(format!("unexpected character `{c}` in expression `{src}`"));
        }
    }
    Ok(out)
}

struct Parser {
    toks: Vec<Tok>,
    pos: usize,
}

impl Parser {
    fn peek_op(&self) -> Option<char> {
        match self.toks.get(self.pos) {
            Some(Tok::Op(c)) => Some(*c),
            _ => None,
        }
    }
    fn sum(&mut self) -> Result<Expr, String> {
        let mut e = self.product()?;
        while let Some(op @ ('+' | '-')) = self.peek_op() {
            self.pos += 1;
            e = Expr::Bin(op, Box::new(e), Box::new(self.product()?));
        }
        Ok(e)
    }
    fn product(&mut self) -> Result<Expr, String> {
        let mut e = self.unary()?;
        while let Some(op @ ('*' | '/')) = self.peek_op() {
            self.pos += 1;
            e = Expr::Bin(op, Box::new(e), Box::new(self.unary()?));
        }
        Ok(e)
    }
    fn unary(&mut self) -> Result<Expr, String> {
        match self.peek_op() {
            Some('-') => {
                self.pos += 1;
                Ok(Expr::Neg(Box::new(self.unary()?)))
            }
            Some('+') => {
                self.pos += 1;
                self.unary()
            }
            _ => self.power(),
        }
    }
    fn power(&mut self) -> Result<Expr, String> {
        let base = self.atom()?;
        if self.peek_op() == Some('^') {
            self.pos += 1;
            // Right-associative; the exponent may carry a sign.
            return Ok(Expr::Bin('^', Box::new(base), Box::new(self.unary()?)));
        }
        Ok(base)
    }
    fn atom(&mut self) -> Result<Expr, String> {
        let t = self.toks.get(self.pos).cloned().ok_or("expression ends too early")?;
        self.pos += 1;
        match t {
            Tok::Num(v) => Ok(Expr::Num(v)),
            Tok::Op('(') => {
                let e = self.sum()?;
                if self.peek_op() != Some(')') {
                    return Err("missing `)`".into());
                }
                self.pos += 1;
                Ok(e)
            }
            Tok::Ident(name) => match name.as_str() {
                "x" => Ok(Expr::X),
                "y" => Ok(Expr::Y),
                "pi" => Ok(Expr::Num(std::f64::consts::PI)),
                _ => {
                    let f: fn(f64) -> f64 = match name.as_str() {
                        "sin" => f64::sin,
                        "cos" => f64::cos,
                        "tan" => f64::tan,
                        "exp" => f64::exp,
                        "sqrt" => f64::sqrt,
                        "abs" => f64::abs,
                        "tanh" => f64::tanh,
                        "sinh" => f64::sinh,
                        "cosh" => f64::cosh,
                        "step" => |v: f64| if v > 0.0 { 1.0 } else { 0.0 },
                        _ => {
                            return Err(format!(
                                "unknown name `{name}` (expected x, y, pi or one of sin cos tan exp sqrt abs tanh sinh cosh step)"
                            ));
                        }
                    };
                    if self.peek_op() != Some('(') {
                        return Err(format!("`{name}` must be followed by `(`"));
                    }
                    self.pos += 1;
                    let arg = self.sum()?;
                    if self.peek_op() != Some(')') {
                        return Err(format!("missing `)` after the argument of `{name}`"));
                    }
                    self.pos += 1;
                    Ok(Expr::Call(f, Box::new(arg)))
                }
            },
            Tok::Op(c) => Err(format!("unexpected `{c}`")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Expr;

    #[test]
    fn evaluates() {
        let e = Expr::parse("-cos(2*pi*x)*sin(2*pi*y) + 2^3^0 - 1.5e-1*-2").unwrap();
        let (x, y) = (0.1, 0.3);
        let want = -(2.0 * std::f64::consts::PI * x).cos() * (2.0 * std::f64::consts::PI * y).sin() + 2.0 + 0.3;
        assert!((e.eval(x, y) - want).abs() < 1e-14);
    }

    #[test]
    fn errors_name_the_problem() {
        assert!(Expr::parse("sin x").unwrap_err().contains("followed by"));
        assert!(Expr::parse("foo(x)").unwrap_err().contains("unknown name `foo`"));
        assert!(Expr::parse("(x").unwrap_err().contains("missing"));
        assert!(Expr::parse("x $ y").unwrap_err().contains("unexpected character"));
    }
}
