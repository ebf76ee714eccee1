fn main() {
    afl::fuzz!(|data: &[u8]| formation_fuzz::certify_input(data));
}
