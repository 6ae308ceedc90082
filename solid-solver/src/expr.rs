//! Small arithmetic expressions of the reference position and time, for prescribed tractions:
//! `"-1000*sin(2*pi*(x - 1.5*t))"`.
//!
//! Grammar (usual precedence, `^` right-associative, binds tighter than unary minus):
//! `expr = term (('+'|'-') term)*`, `term = unary (('*'|'/') unary)*`,
//! `unary = '-' unary | power`, `power = atom ('^' unary)?`,
//! `atom = number | x | y | t | pi | func '(' expr ')' | '(' expr ')'`.

/// A parsed expression.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    /// A constant: a number literal, or `pi`.
    Num(f64),
    /// A variable: 0 = x, 1 = y (reference position, m), 2 = t (time, s).
    Var(u8),
    /// Unary minus of the operand.
    Neg(Box<Expr>),
    /// A binary operation, `'+'`, `'-'`, `'*'`, `'/'` or `'^'` (power; any other character
    /// evaluates as a power too), on the left and right operands.
    Bin(char, Box<Expr>, Box<Expr>),
    /// A function applied to its argument.
    Call(Func, Box<Expr>),
}

/// Functions of one argument.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Func {
    /// `sin` (argument in radians).
    Sin,
    /// `cos` (argument in radians).
    Cos,
    /// `tan` (argument in radians).
    Tan,
    /// `exp`, the exponential.
    Exp,
    /// `ln`, the natural logarithm (NaN for a negative argument).
    Ln,
    /// `sqrt`, the square root (NaN for a negative argument).
    Sqrt,
    /// `abs`, the absolute value.
    Abs,
    /// `tanh`, the hyperbolic tangent.
    Tanh,
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Expr {
    /// Parses `text`; the error says what was expected and at which character.
    pub fn parse(text: &str) -> Result<Expr, String> {
        let mut p = Parser {
            s: text.as_bytes(),
            i: 0,
        };
        let e = p.expr()?;
        p.skip();
        if p.i < p.s.len() {
            return Err(format!(
                "unexpected '{}' at character {}",
                p.s[p.i] as char,
                p.i + 1
            ));
        }
        Ok(e)
    }

    /// Value at reference position (x, y) and time t.
    pub fn eval(&self, x: f64, y: f64, t: f64) -> f64 {
        match self {
            Expr::Num(v) => *v,
            Expr::Var(0) => x,
            Expr::Var(1) => y,
            Expr::Var(_) => t,
            Expr::Neg(a) => -a.eval(x, y, t),
            Expr::Bin(op, a, b) => {
                let (a, b) = (a.eval(x, y, t), b.eval(x, y, t));
                match op {
                    '+' => a + b,
                    '-' => a - b,
                    '*' => a * b,
                    '/' => a / b,
                    _ => a.powf(b),
                }
            }
            Expr::Call(f, a) => {
                let a = a.eval(x, y, t);
                match f {
                    Func::Sin => a.sin(),
                    Func::Cos => a.cos(),
                    Func::Tan => a.tan(),
                    Func::Exp => a.exp(),
                    Func::Ln => a.ln(),
                    Func::Sqrt => a.sqrt(),
                    Func::Abs => a.abs(),
                    Func::Tanh => a.tanh(),
                }
            }
        }
    }

    /// True when the expression is the constant zero (lets the solver skip the patch).
    pub fn is_zero(&self) -> bool {
        matches!(self, Expr::Num(v) if *v == 0.0)
    }
}

impl Parser<'_> {
    fn skip(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip();
        self.s.get(self.i).copied()
    }

    fn expr(&mut self) -> Result<Expr, String> {
        let mut e = self.term()?;
        while let Some(c @ (b'+' | b'-')) = self.peek() {
            self.i += 1;
            e = Expr::Bin(c as char, Box::new(e), Box::new(self.term()?));
        }
        Ok(e)
    }

    fn term(&mut self) -> Result<Expr, String> {
        let mut e = self.unary()?;
        while let Some(c @ (b'*' | b'/')) = self.peek() {
            self.i += 1;
            e = Expr::Bin(c as char, Box::new(e), Box::new(self.unary()?));
        }
        Ok(e)
    }

    fn unary(&mut self) -> Result<Expr, String> {
        if self.peek() == Some(b'-') {
            self.i += 1;
            return Ok(Expr::Neg(Box::new(self.unary()?)));
        }
        if self.peek() == Some(b'+') {
            self.i += 1;
            return self.unary();
        }
        let base = self.atom()?;
        if self.peek() == Some(b'^') {
            self.i += 1;
            return Ok(Expr::Bin('^', Box::new(base), Box::new(self.unary()?)));
        }
        Ok(base)
    }

    fn atom(&mut self) -> Result<Expr, String> {
        let at = self.i + 1;
        match self.peek() {
            None => Err("unexpected end of expression".into()),
            Some(b'(') => {
                self.i += 1;
                let e = self.expr()?;
                self.close(at)?;
                Ok(e)
            }
            Some(c) if c.is_ascii_digit() || c == b'.' => {
                let start = self.i;
                while self.i < self.s.len() {
                    let c = self.s[self.i];
                    let exp_sign = (c == b'+' || c == b'-')
                        && self.i > start
                        && matches!(self.s[self.i - 1], b'e' | b'E');
                    if c.is_ascii_digit() || c == b'.' || c == b'e' || c == b'E' || exp_sign {
                        self.i += 1;
                    } else {
                        break;
                    }
                }
                let text = String::from_utf8_lossy(&self.s[start..self.i]);
                text.parse::<f64>()
                    .map(Expr::Num)
                    .map_err(|_| format!("bad number '{text}' at character {at}"))
            }
            Some(c) if c.is_ascii_alphabetic() => {
                let start = self.i;
                while self.i < self.s.len()
                    && (self.s[self.i].is_ascii_alphanumeric() || self.s[self.i] == b'_')
                {
                    self.i += 1;
                }
                let name = String::from_utf8_lossy(&self.s[start..self.i]).to_string();
                let func = match name.as_str() {
                    "x" => return Ok(Expr::Var(0)),
                    "y" => return Ok(Expr::Var(1)),
                    "t" => return Ok(Expr::Var(2)),
                    "pi" => return Ok(Expr::Num(std::f64::consts::PI)),
                    "sin" => Func::Sin,
                    "cos" => Func::Cos,
                    "tan" => Func::Tan,
                    "exp" => Func::Exp,
                    "ln" => Func::Ln,
                    "sqrt" => Func::Sqrt,
                    "abs" => Func::Abs,
                    "tanh" => Func::Tanh,
                    _ => {
                        return Err(format!(
                            "unknown name '{name}' at character {at} (variables x, y, t, \
                             constant pi, functions sin cos tan exp ln sqrt abs tanh)"
                        ));
                    }
                };
                let open = self.i + 1;
                if self.peek() != Some(b'(') {
                    return Err(format!("expected '(' after '{name}' at character {open}"));
                }
                self.i += 1;
                let arg = self.expr()?;
                self.close(open)?;
                Ok(Expr::Call(func, Box::new(arg)))
            }
            Some(c) => Err(format!("unexpected '{}' at character {at}", c as char)),
        }
    }

    fn close(&mut self, open: usize) -> Result<(), String> {
        if self.peek() == Some(b')') {
            self.i += 1;
            Ok(())
        } else {
            Err(format!("missing ')' for '(' at character {open}"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluates_with_precedence() {
        let e = Expr::parse("1 + 2*3^2 - -4/2").unwrap();
        assert_eq!(e.eval(0.0, 0.0, 0.0), 1.0 + 18.0 + 2.0);
        let e = Expr::parse("-2^2").unwrap();
        assert_eq!(e.eval(0.0, 0.0, 0.0), -4.0);
        let e = Expr::parse("-1e3*sin(2*pi*(x - 0.5*t)) + y").unwrap();
        let v = e.eval(0.25, 3.0, 0.0);
        assert!((v - (-1000.0 + 3.0)).abs() < 1e-9, "{v}");
        assert!(Expr::parse(" 0 ").unwrap().is_zero());
        assert_eq!(Expr::parse("2.5E-1").unwrap().eval(0.0, 0.0, 0.0), 0.25);
    }

    #[test]
    fn errors_say_where() {
        assert_eq!(
            Expr::parse("2*z").unwrap_err(),
            "unknown name 'z' at character 3 (variables x, y, t, constant pi, functions sin \
             cos tan exp ln sqrt abs tanh)"
        );
        assert_eq!(
            Expr::parse("sin(x").unwrap_err(),
            "missing ')' for '(' at character 4"
        );
        assert_eq!(
            Expr::parse("1 2").unwrap_err(),
            "unexpected '2' at character 3"
        );
        assert_eq!(Expr::parse("").unwrap_err(), "unexpected end of expression");
    }
}
