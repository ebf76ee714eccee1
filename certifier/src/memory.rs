//! How much memory an SDP will take, checked against the machine before Clarabel starts
//! (issue 12: an oversized certificate used to abort on a failed multi-terabyte allocation).
//!
//! Clarabel's KKT system holds, for every PSD cone of dimension d, a dense block of
//! svec(d)^2 numbers (svec(d) = d (d + 1) / 2), and its factorisation and work copies take a
//! few times that. The model below is fitted to `certifier_node bench` (peak resident memory,
//! README): [`BYTES_PER_KKT_ENTRY`] x sum of svec(d)^2 + [`BASE_BYTES`] gives 12 MiB for the
//! paper formulation of N = 6 (Gram 20; measured 12.5 MiB) and 456 MiB for N = 20 (Gram 76;
//! measured 454.5 MiB), and within 3% of the structured formulation's single clique on a
//! complete graph K_N with one parameter (N = 30, 40, 50: 155, 481, 1177 MiB estimated,
//! 159, 488, 1189 MiB measured). [`margin_dims`] gives a margin program's blocks
//! before it is built (building the 401-agent ring with 400 chords alone took 1.7 GB).

/// The process before any SDP (binary, scenario, sampling).
pub const BASE_BYTES: u64 = 10 << 20;

/// Bytes per entry of a PSD cone's dense KKT block: 8 for the number, times about 6.5 for the
/// factorisation and Clarabel's copies (fitted, module docs).
pub const BYTES_PER_KKT_ENTRY: u64 = 52;

/// The estimated peak memory of solving an SDP with PSD cones of these dimensions.
pub fn estimated_bytes(psd_dims: &[usize]) -> u64 {
    let entries: u64 = psd_dims
        .iter()
        .map(|&d| {
            let svec = (d as u64).saturating_mul(d as u64 + 1) / 2;
            svec.saturating_mul(svec)
        })
        .fold(0, u64::saturating_add);
    BASE_BYTES.saturating_add(entries.saturating_mul(BYTES_PER_KKT_ENTRY))
}

/// `MemAvailable` of /proc/meminfo, when it can be read.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_mem_available(&text)
}

fn parse_mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// What to suggest when an SDP is refused: never the option already in use, and never a
/// degree to lower that is already 0. The degrees are the halves d_P, d_R of --p-degree and
/// --r-degree (the multipliers P, R_i have degree 2 d_P, 2 d_R).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Advice {
    /// The paper formulation (dense Gram matrix): the structured one scales.
    Paper { d_p: u32, d_r: u32 },
    /// The structured formulation (or the lifted program) is already in use: its blocks are
    /// the cliques of a chordal extension of the graph, times the monomials per node.
    Structured { d_r: u32 },
}

impl Advice {
    fn text(self) -> String {
        match self {
            Advice::Paper { d_p, d_r } => {
                let lower: Vec<&str> = [(d_p, "--p-degree"), (d_r, "--r-degree")]
                    .into_iter()
                    .filter(|&(d, _)| d > 0)
                    .map(|(_, flag)| flag)
                    .collect();
                let mut text =
                    "use the structured formulation (--formulation structured)".to_string();
                if !lower.is_empty() {
                    text += &format!(" or lower {}", lower.join(" / "));
                }
                text
            }
            Advice::Structured { d_r } => {
                let lower = if d_r > 0 { "lower --r-degree, " } else { "" };
                format!(
                    "the structured formulation is already in use and its blocks are the graph's \
                     cliques (a chordal extension of L_g) times the monomials per node: {lower}use \
                     fewer parameters, or a sparser graph"
                )
            }
        }
    }
}

/// The model's fit is within 25% of the measured peaks (tests below), so an SDP is refused
/// when its estimate exceeds this share of the available memory: one estimated at 22.4 GiB
/// would otherwise start on a machine with 22.9 GiB and exhaust it.
pub const USABLE_SHARE: f64 = 0.8;

/// Refuses an SDP whose estimate exceeds [`USABLE_SHARE`] of `available` (None: unknown,
/// nothing refused), with the figures and `advice`.
pub fn check(psd_dims: &[usize], available: Option<u64>, advice: Advice) -> Result<(), String> {
    let need = estimated_bytes(psd_dims);
    match available {
        Some(have) if need as f64 > USABLE_SHARE * have as f64 => {
            let largest = psd_dims.iter().max().copied().unwrap_or(0);
            Err(format!(
                "the SDP ({} PSD blocks, the largest {largest} x {largest}) needs about {} of \
                 memory to solve, and this machine has {} available: {}",
                psd_dims.len(),
                human(need),
                human(have),
                advice.text()
            ))
        }
        _ => Ok(()),
    }
}

/// The PSD block sizes of a margin program (`problems::build_margin`) before it is built,
/// as [`estimated_bytes`] will count them after: one block of dim x l for the layouts that
/// leave the decomposition to Clarabel (dense, pattern, chordal-pattern), else the maximal
/// cliques of the chordal extension of L_hat's pattern (`sos::chordal_extension`, as
/// `build_margin` does) times `l` monomials per node. Term sparsity may split a clique's
/// block further (K70 with two parameters: 207 rows here, at most 104 built), so this is an
/// upper bound on what is built, used to refuse before building.
pub fn margin_dims(
    lhat: &crate::basis::SymMatPoly,
    l: usize,
    sparsity: crate::problems::Sparsity,
) -> Vec<usize> {
    use crate::problems::Sparsity;
    match sparsity {
        Sparsity::Dense | Sparsity::Pattern | Sparsity::ChordalPattern => {
            vec![lhat.dim.saturating_mul(l)]
        }
        Sparsity::Cliques | Sparsity::GramChordal => {
            let pattern = crate::problems::pattern_of(lhat);
            let (_, cliques) = crate::sos::chordal_extension(lhat.dim, &pattern);
            cliques.iter().map(|c| c.len() * l).collect()
        }
    }
}

/// `bytes` as GiB (from 1 GiB) or MiB, for messages.
pub fn human(bytes: u64) -> String {
    let gib = bytes as f64 / (1u64 << 30) as f64;
    if gib >= 1.0 {
        format!("{gib:.1} GiB")
    } else {
        format!("{:.0} MiB", bytes as f64 / (1u64 << 20) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIB: f64 = (1u64 << 20) as f64;

    #[test]
    fn the_model_meets_the_measured_peaks() {
        // Paper formulation: one Gram block and P's and R's (bench table, README).
        let n6 = estimated_bytes(&[20, 3, 3]) as f64 / MIB;
        let n20 = estimated_bytes(&[76, 3, 3]) as f64 / MIB;
        assert!((n6 - 12.5).abs() < 0.25 * 12.5, "N = 6: {n6} MiB");
        assert!((n20 - 454.5).abs() < 0.25 * 454.5, "N = 20: {n20} MiB");
        assert!(
            estimated_bytes(&[1_000_000]) == u64::MAX || estimated_bytes(&[1_000_000]) > 1 << 50
        );
    }

    #[test]
    fn an_sdp_larger_than_the_machine_is_refused_with_the_figures() {
        let dims = [796, 5, 5];
        let err = check(&dims, Some(8 << 30), Advice::Paper { d_p: 1, d_r: 1 }).unwrap_err();
        assert!(
            err.starts_with("the SDP (3 PSD blocks, the largest 796 x 796) needs about"),
            "{err}"
        );
        assert!(err.contains("this machine has 8.0 GiB available"), "{err}");
        assert!(err.ends_with("(--formulation structured) or lower --p-degree / --r-degree"));
        let zero = Advice::Paper { d_p: 0, d_r: 0 };
        let err = check(&dims, Some(8 << 30), zero).unwrap_err();
        assert!(err.ends_with("(--formulation structured)"), "{err}");
        assert!(check(&[76, 3, 3], Some(8 << 30), zero).is_ok());
        assert!(
            check(&dims, None, zero).is_ok(),
            "unknown memory refuses nothing"
        );
    }

    /// Under the structured formulation the message never suggests it; and an SDP whose
    /// estimate is within the model's error of all the memory there is, is refused.
    #[test]
    fn the_advice_never_names_the_option_in_use_and_a_margin_is_kept() {
        let dims = [796, 5, 5];
        let err = check(&dims, Some(8 << 30), Advice::Structured { d_r: 1 }).unwrap_err();
        assert!(!err.contains("--formulation structured"), "{err}");
        assert!(
            err.contains("already in use") && err.contains("lower --r-degree"),
            "{err}"
        );
        // --r-degree 0 (the default) cannot be lowered: not suggested.
        let structured = Advice::Structured { d_r: 0 };
        let err = check(&dims, Some(8 << 30), structured).unwrap_err();
        assert!(!err.contains("--r-degree"), "{err}");
        assert!(
            err.contains("use fewer parameters, or a sparser graph"),
            "{err}"
        );
        let need = estimated_bytes(&[207]);
        assert!(check(&[207], Some(need + need / 50), structured).is_err());
        assert!(check(&[207], Some(need * 2), structured).is_ok());
    }

    #[test]
    fn mem_available_is_read_from_meminfo() {
        let text = "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:   20000000 kB\n";
        assert_eq!(parse_mem_available(text), Some(20_000_000 * 1024));
        assert_eq!(parse_mem_available("MemTotal: 1 kB\n"), None);
        assert!(available_bytes().is_some_and(|b| b > 0));
    }
}
