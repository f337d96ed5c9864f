use std::time::Instant;
fn main() {
    let signal = talkface::audio::speechlike(60.0, 16_000);
    let config = talkface::features::FeatureConfig::default();
    for _ in 0..5 {
        let t = Instant::now();
        let r = talkface::audio::resample(&signal, 8040).unwrap();
        let t1 = t.elapsed();
        let times = config.fixed_times(60.0);
        let t = Instant::now();
        let f = talkface::features::extract_parallel(&config, &r, &times).unwrap();
        let t2 = t.elapsed();
        let t = Instant::now();
        let f1 = talkface::features::FeatureExtractor::new(&config).unwrap().extract(&r, &times).unwrap();
        let t3 = t.elapsed();
        assert_eq!(f, f1);
        println!("resample {t1:?} parallel {t2:?} single {t3:?}");
    }
}
