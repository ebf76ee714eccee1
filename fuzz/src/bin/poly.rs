fn main() {
    afl::fuzz!(|data: &[u8]| formation_fuzz::poly(data));
}
