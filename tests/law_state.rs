//! State equation: sound speed against the finite-difference derivative of P, Eq. 26.
use grainsph::law::{StateEquation, StateForm};

fn forms() -> Vec<StateEquation> {
    let base = StateEquation {
        form: StateForm::GutfraindSavage,
        gamma: 2.0e5,
        rho_0: 1375.0,
        rho_max: 1600.0,
        shape: 0.0,
    };
    vec![
        base,
        StateEquation {
            form: StateForm::Power,
            shape: 2.5,
            ..base
        },
        StateEquation {
            form: StateForm::Power,
            shape: 1.0,
            ..base
        },
        StateEquation {
            form: StateForm::Exponential,
            shape: 40.0,
            ..base
        },
    ]
}

#[test]
fn sound_speed_is_sqrt_of_fd_derivative_of_pressure() {
    for s in forms() {
        for k in 1..20 {
            let rho = s.rho_0 + (s.rho_max - s.rho_0) * k as f64 / 20.5;
            // Central difference, h = 1e-3 kg/m^3: truncation h^2 P'''/6 relative to P' is
            // below 1e-7 here (the nearest singularity is >= 10 kg/m^3 away), round-off ~1e-10.
            let h = 1e-3;
            let dp = (s.pressure(rho + h) - s.pressure(rho - h)) / (2.0 * h);
            let c = s.sound_speed(rho);
            assert!(
                (c * c / dp - 1.0).abs() < 1e-6,
                "{:?} rho {rho}: s^2 {} vs dP/drho {dp}",
                s.form,
                c * c
            );
        }
    }
}

#[test]
fn default_form_matches_eq_26() {
    let s = forms()[0];
    for rho in [1376.0, 1450.0, 1550.0, 1599.0] {
        let eq26 = (s.gamma * (s.rho_max - s.rho_0)).sqrt() / (s.rho_max - rho);
        assert!((s.sound_speed(rho) / eq26 - 1.0).abs() < 1e-12);
        let p = s.gamma * (rho - s.rho_0) / (s.rho_max - rho);
        assert!((s.pressure(rho) / p - 1.0).abs() < 1e-12);
    }
}

#[test]
fn pressure_vanishes_below_rho_0_and_is_capped_below_rho_max() {
    for s in forms() {
        assert_eq!(s.pressure(s.rho_0), 0.0);
        assert_eq!(s.pressure(0.5 * s.rho_0), 0.0);
        let cap = s.pressure(s.rho_cap());
        assert!(cap.is_finite());
        assert_eq!(s.pressure(s.rho_max * 1.1), cap);
        // Sound speed below rho_0 is the one-sided limit from above (continuous).
        let above = s.sound_speed(s.rho_0 + 1e-9);
        assert!((s.sound_speed(s.rho_0 - 10.0) - above).abs() <= 1e-6 * above.max(1.0));
    }
}

#[test]
fn impossible_state_equations_are_rejected() {
    let s = forms()[0];
    assert!(StateEquation {
        rho_max: s.rho_0,
        ..s
    }
    .check()
    .unwrap()
    .contains("rho_max"));
    assert!(StateEquation { gamma: -1.0, ..s }
        .check()
        .unwrap()
        .contains("stiffness"));
    assert!(StateEquation {
        form: StateForm::Power,
        shape: 0.5,
        ..s
    }
    .check()
    .is_some());
    assert!(s.check().is_none());
}
