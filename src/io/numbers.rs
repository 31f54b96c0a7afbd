//! Short decimal text of numbers for people to read: plot tick labels and figures such as
//! percentages. A value is written with the fewest significant digits that give it back
//! within a tolerance, so float noise (`0.30000000000000004`, `9.999999999998e-5`) never
//! reaches a label, in plain (`0.01`) or exponent (`1e-5`) notation.

/// Decimal digits and exponent of a number: the value is `0.d₁d₂… × 10^(exponent + 1)`,
/// i.e. `d₁.d₂… × 10^exponent`.
struct Decimal {
    negative: bool,
    digits: Vec<u8>,
    exponent: i32,
}

impl Decimal {
    /// `value` rounded to `significant` digits (at least 1).
    fn of(value: f64, significant: usize) -> Self {
        let text = format!("{:.*e}", significant.max(1) - 1, value.abs());
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        let mut digits: Vec<u8> = mantissa
            .bytes()
            .filter(u8::is_ascii_digit)
            .map(|b| b - b'0')
            .collect();
        while digits.len() > 1 && digits.last() == Some(&0) {
            digits.pop();
        }
        Self {
            negative: value < 0.0 && digits.iter().any(|&d| d != 0),
            digits,
            exponent: exponent.parse().unwrap_or(0),
        }
    }

    fn is_zero(&self) -> bool {
        self.digits.iter().all(|&d| d == 0)
    }

    fn sign(&self) -> &'static str {
        if self.negative {
            "-"
        } else {
            ""
        }
    }

    /// Plain notation: `0.00001`, `1500`, `12.5`.
    fn plain(&self) -> String {
        if self.is_zero() {
            return "0".into();
        }
        let digits: String = self.digits.iter().map(|d| char::from(b'0' + d)).collect();
        let n = self.digits.len() as i32;
        let body = if self.exponent < 0 {
            format!("0.{}{digits}", "0".repeat((-self.exponent - 1) as usize))
        } else if self.exponent + 1 >= n {
            format!("{digits}{}", "0".repeat((self.exponent + 1 - n) as usize))
        } else {
            let (whole, fraction) = digits.split_at(self.exponent as usize + 1);
            format!("{whole}.{fraction}")
        };
        format!("{}{body}", self.sign())
    }

    /// Exponent notation: `1e-5`, `2.5e4`.
    fn scientific(&self) -> String {
        if self.is_zero() {
            return "0".into();
        }
        let digits: String = self.digits.iter().map(|d| char::from(b'0' + d)).collect();
        let (first, rest) = digits.split_at(1);
        let point = if rest.is_empty() { "" } else { "." };
        format!("{}{first}{point}{rest}e{}", self.sign(), self.exponent)
    }
}

/// The fewest significant digits that give `value` back within `tolerance` (absolute).
fn shortest(value: f64, tolerance: f64) -> Decimal {
    if value.abs() <= tolerance {
        return Decimal::of(0.0, 1);
    }
    for significant in 1..17 {
        let d = Decimal::of(value, significant);
        let back: f64 = d.scientific().parse().unwrap_or(f64::NAN);
        if (back - value).abs() <= tolerance {
            return d;
        }
    }
    Decimal::of(value, 17)
}

fn non_finite(value: f64) -> Option<String> {
    if value.is_nan() {
        Some("NaN".into())
    } else if value.is_infinite() {
        Some(if value > 0.0 { "inf" } else { "-inf" }.into())
    } else {
        None
    }
}

/// A tick value as short as it can be written and still be exact (to one part in 10⁹):
/// plain or exponent notation, whichever is shorter (plain on a tie). `9.999999999998e-5`
/// gives `1e-4`, `0.1 + 0.2` gives `0.3`, `0.01` stays `0.01`.
pub fn tick_label(value: f64) -> String {
    if let Some(text) = non_finite(value) {
        return text;
    }
    let d = shortest(value, 1e-9 * value.abs());
    let (plain, scientific) = (d.plain(), d.scientific());
    if scientific.len() < plain.len() {
        scientific
    } else {
        plain
    }
}

/// The labels of one axis's ticks, exact to `resolution` (a millionth of the tick step
/// suits: the noise of `k × step` is far below it), all in the same notation: the one whose
/// longest label is shorter (plain on a tie).
pub fn axis_labels(ticks: &[f64], resolution: f64) -> Vec<String> {
    let decimals: Vec<Option<Decimal>> = ticks
        .iter()
        .map(|&v| {
            non_finite(v).is_none().then(|| {
                // Relative tolerance as well, for log axes whose ticks span decades.
                shortest(v, resolution.abs().max(1e-9 * v.abs()))
            })
        })
        .collect();
    let render = |scientific: bool| -> Vec<String> {
        decimals
            .iter()
            .zip(ticks)
            .map(|(d, &v)| match d {
                Some(d) if scientific => d.scientific(),
                Some(d) => d.plain(),
                None => non_finite(v).unwrap_or_default(),
            })
            .collect()
    };
    let longest = |labels: &[String]| labels.iter().map(String::len).max().unwrap_or(0);
    let (plain, scientific) = (render(false), render(true));
    if longest(&scientific) < longest(&plain) {
        scientific
    } else {
        plain
    }
}

/// `value` with `digits` significant digits, trailing zeros dropped, in plain notation:
/// with 3 digits, 0.2604 gives `0.26`, 20.000000000000004 gives `20`, 12.5 gives `12.5`.
pub fn significant(value: f64, digits: usize) -> String {
    if let Some(text) = non_finite(value) {
        return text;
    }
    Decimal::of(value, digits).plain()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_drop_float_noise() {
        assert_eq!(tick_label(9.999999999998e-6 * 10.0), "1e-4");
        assert_eq!(tick_label(9.999999999998e-7 * 10.0), "1e-5");
        assert_eq!(tick_label(0.1 + 0.2), "0.3");
        assert_eq!(tick_label(0.0099999999999998), "0.01");
        assert_eq!(tick_label(1e-3), "1e-3");
        assert_eq!(tick_label(0.1), "0.1");
        assert_eq!(tick_label(1.0), "1");
        assert_eq!(tick_label(100.0), "100");
        assert_eq!(tick_label(1e4), "1e4");
        assert_eq!(tick_label(1500.0), "1500");
        assert_eq!(tick_label(-2.5), "-2.5");
        assert_eq!(tick_label(0.0), "0");
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(tick_label(1.2345678), "1.2345678");
    }

    #[test]
    fn an_axis_keeps_one_notation() {
        let step = 0.1;
        let ticks: Vec<f64> = (0..=4).map(|k| k as f64 * step).collect();
        assert_eq!(
            axis_labels(&ticks, 1e-6 * step),
            ["0", "0.1", "0.2", "0.3", "0.4"]
        );
        // 0.30000000000000004 and a noisy zero.
        assert_eq!(
            axis_labels(&[-5.551115123125783e-17, 0.1 + 0.2], 1e-7),
            ["0", "0.3"]
        );
        let ticks = [0.0, 5000.0, 10000.0, 15000.0, 20000.0];
        assert_eq!(
            axis_labels(&ticks, 1e-3),
            ["0", "5000", "10000", "15000", "20000"]
        );
        let decades: Vec<f64> = (-11..=-3).map(|e| 10f64.powi(e)).collect();
        let labels = axis_labels(&decades, 0.0);
        assert_eq!(labels.first().unwrap(), "1e-11");
        assert_eq!(labels.last().unwrap(), "1e-3");
        assert_eq!(
            axis_labels(&[0.01, 0.1, 1.0, 10.0], 0.0),
            ["0.01", "0.1", "1", "10"]
        );
        assert_eq!(
            axis_labels(&[0.0, 2e-4, 4e-4], 2e-10),
            ["0", "2e-4", "4e-4"]
        );
    }

    #[test]
    fn significant_digits() {
        assert_eq!(significant(0.2604, 3), "0.26");
        assert_eq!(significant(100.0 * 0.2, 3), "20");
        assert_eq!(significant(12.5, 3), "12.5");
        assert_eq!(significant(0.0, 3), "0");
        assert_eq!(significant(150.4, 3), "150");
        assert_eq!(significant(1234.5, 3), "1230");
    }
}
