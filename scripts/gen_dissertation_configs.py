#!/usr/bin/env python3
"""Writes configs/default.json and configs/dissertation/*.json (ch. 4 / appendix A linear analysis,
ch. 5 cases, ch. 6 hardware).

The configs are committed; this script records where every number comes from. Run it after
changing a shared setting:  python3 scripts/gen_dissertation_configs.py
"""
import json, os, copy

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "configs")

TF = {  # Fig. 4.7 (MATLAB, Tustin plant, 50 kHz) and Table 6.1 (hardware tuned)
    "ch5": {
        "notch": "0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)",
        "lag": "0.010 (z+1)/(z-1) * (z-0.85)/(z-0.97)",
        "lead": "0.034 (z+1)/(z-1) * (z-0.75)/(z-0.25)",
        "pi": "0.01 (z+1)/(z-1)",
    },
    "ch6": {
        "notch": "0.22 (z-0.7)/(z-1) * (z^2-1.924z+0.977)/(z^2-1.745z+0.793)",
        "lag": "0.009 (z+1)/(z-1) * (z-0.85)/(z-0.95)",
        "pi": "0.009 (z+1)/(z-1)",
    },
}
NAMES = {"open": "open loop", "notch": "PI + notch", "lag": "PI + lag", "lead": "PI + lead", "pi": "PI"}

# Ch. 5 PSIM closed loop (Fig. 5.4, 5.5): 415 g PPA40L, 20 V/V amplifier with 300 kHz bandwidth,
# -8 mV/um sensor with 10 kHz bandwidth, divide-by-3, 50 kHz ADC/DAC. The PSIM DAC spans
# 0..7.5 V so that 44 um needs 150 V "as usual" (ch. 5.3); it clips at 0 V (Fig. 5.9).
CH5_CHAIN = {
    "amplifier": {"gain": 20, "bandwidth": "300kHz", "v_out_min": "-20V", "v_out_max": "150V",
                  "i_source_max": "40A", "i_sink_max": "25A"},
    "sensor": {"gain": "-8mV/um", "offset": "1V", "bandwidth": "10kHz"},
    "divider": {"ratio": 0.333333333333, "bandwidth": "0Hz"},
    "adc": {"v_min": "0V", "v_max": "3.3V", "bits": 16},
    "dac": {"v_min": "0V", "v_max": "7.5V", "bits": 12},
    "mapping": {"x_max": "auto"},
}
# Ch. 6 hardware (Fig. 6.1, 6.5): F28379D DAC 0..3.3 V (linear 0.3..3.0 V) -> 0..66 V, inverted
# probe (x = (V_base - V_ADC)/8000/K_divider), 1/3 divider with 35 kHz low-pass.
CH6_CHAIN = {
    "amplifier": {"gain": 20, "bandwidth": "300kHz", "v_out_min": "-20V", "v_out_max": "150V",
                  "i_source_max": "40A", "i_sink_max": "25A"},
    "sensor": {"gain": "-8mV/um", "offset": "3V", "bandwidth": "10kHz"},
    "divider": {"ratio": 0.336, "bandwidth": "35kHz"},
    "adc": {"v_min": "0V", "v_max": "3.3V", "bits": 16},
    "dac": {"v_min": "0V", "v_max": "3.3V", "bits": 12, "linear_min": "0.3V", "linear_max": "3V"},
    "mapping": {"x_max": "auto"},
}
ACT = {"preset": "PPA40L", "load": "415g"}


def controller(kind, ch):
    # Ch. 5 (PSIM): the ZOH element after the SimCoder C block applies each output one sample
    # later (delay_samples 1). Ch. 6 (F28379D): the DAC is written 7.74 us into the 20 us
    # interrupt; modelled without the extra sample.
    delay = 1 if ch == "ch5" else 0
    if kind == "open":
        return {"type": "open_loop", "sample_rate": "50kHz", "delay_samples": delay}
    return {"type": "feedback", "sample_rate": "50kHz", "tf": TF[ch][kind], "delay_samples": delay}


def ch5(case, kind):
    tail = {"1": "1ms", "2": "150us", "3": "150us"}[case]
    what = {"1": "full switching cycle, t_tail 1 ms (Fig. 5.8)",
            "2": "high-frequency vibration attenuation, t_tail 150 us (Fig. 5.9)",
            "3": "low-frequency noise: 200 Hz, 5 um p-p base vibration from release (Fig. 5.10)"}[case]
    c = {
        "$schema": "../schema.json",
        "name": f"ch5-case{case}-{kind}",
        "description": f"Dissertation ch. 5.3 case {case}: {what}; {NAMES[kind]}.",
        "actuator": ACT,
        "chain": copy.deepcopy(CH5_CHAIN),
        "controller": controller(kind, "ch5"),
        "reference": {"type": "trapezoid", "x_start": "0um", "x_high": "44um", "x_low": "4um",
                      "t_lead": "10ms", "t_hold": "10ms", "t_tail": tail},
        "simulation": {"t_end": "40ms", "output_dt": "1us"},
    }
    if case == "1":
        # Fig. 5.8: SAFETY and RELEASE are single steps; CHARGE bounces as a square wave.
        c["triggers"] = {"qualification_samples": 3,
                         "safety": {"type": "step", "t": "0.5ms"},
                         "charge": {"type": "square", "t": "1ms", "period": "2ms", "duty": "50%"},
                         "release": {"type": "step", "t": "21ms"}}
        c["simulation"]["t_end"] = "40ms"
    if case == "3":
        c["disturbance"] = {"base_vibration": {"frequency": "200Hz", "amplitude_pp": "5um", "start": "release"}}
    return c


def ch6(kind):
    return {
        "$schema": "../schema.json",
        "name": f"ch6-tail140us-{kind}",
        "description": f"Dissertation ch. 6.2 hardware scenario: 0 -> 15 -> 5 um, t_tail 140 us, 0-66 V drive, "
                       f"Table 6.1 hardware-tuned coefficients; {NAMES[kind]}.",
        "actuator": ACT,
        "chain": copy.deepcopy(CH6_CHAIN),
        "controller": controller(kind, "ch6"),
        "reference": {"type": "trapezoid", "x_start": "0um", "x_high": "15um", "x_low": "5um",
                      "t_lead": "10ms", "t_hold": "30ms", "t_tail": "140us"},
        "simulation": {"t_end": "60ms", "output_dt": "1us"},
    }


# Ch. 4 / appendix A: the loop of Fig. 4.2 with the normalised plant V_max/x_max G(s) (Table A.1),
# eq. 4.2 alone (no amplifier, sensor or divider dynamics, no computation delay), 50 kHz, Tustin.
CH4_CHAIN = {
    "amplifier": {"gain": 20, "bandwidth": "0Hz", "v_out_min": "-20V", "v_out_max": "150V",
                  "i_source_max": "0A", "i_sink_max": "0A"},
    "sensor": {"gain": "8mV/um", "offset": "0V", "bandwidth": "0Hz"},
    "divider": {"enabled": False},
    "adc": {"v_min": "0V", "v_max": "3.3V", "bits": 16},
    "dac": {"v_min": "0V", "v_max": "7.5V", "bits": 12},
    "mapping": {"x_max": "auto"},
}
# A 10 um step for `piezo-sim run` on the same files (the analysis normalises it to 1).
CH4_STEP = {"type": "step", "x0": "0um", "x1": "10um", "t": "1ms"}


def table41(load):
    # Table 4.1: open-loop normalised G(s), no controller; the margins are those of G under unity
    # feedback. T = 25.5 N/V (the value the ch. 3 text quotes) reproduces the printed margins;
    # Table 3.2's 27 N/V gives 3.5 dB / 4.1 deg for 415 g. The bandwidth is |G|'s -3 dB point.
    return {
        "$schema": "../schema.json",
        "name": f"table4.1-{load}",
        "description": f"Dissertation Table 4.1: open-loop PPA40L, {load} load, T = 25.5 N/V, continuous G(s) "
                       "with unity feedback and no controller.",
        "actuator": {"preset": "PPA40L", "load": load, "T": "25.5N/V"},
        "chain": copy.deepcopy(CH4_CHAIN),
        "controller": {"type": "feedback", "sample_rate": "50kHz", "tf": "1"},
        "reference": CH4_STEP,
        "simulation": {"t_end": "40ms", "output_dt": "20us", "integrator": "exact"},
        "analysis": {"domain": "continuous", "chain_dynamics": False, "step_duration": "40ms"},
    }


TABLE43 = {  # Table 4.3 rows: (C(z), step window long enough to settle)
    "none": ("1", "40ms", "no PI or filter (unity feedback)"),
    "pi": (TF["ch5"]["pi"], "20ms", "PI only"),
    "notch": (TF["ch5"]["notch"], "10ms", "PI + notch"),
    "lead": (TF["ch5"]["lead"], "40ms", "PI + lead"),
    "lag": (TF["ch5"]["lag"], "20ms", "PI + lag"),
    "integrator": ("1/(z-1)", "10ms", "integrator only (unstable)"),
}


def table43(kind, method="tustin"):
    tf, window, what = TABLE43[kind]
    name = f"table4.3-{kind}" if method == "tustin" else "figA.3-zoh"
    desc = (f"Dissertation Table 4.3: Tustin-discretised closed loop at 50 kHz, 415 g, Fig. 4.7 coefficients; {what}."
            if method == "tustin" else
            "Dissertation Fig. A.3: the unity loop with G(s) discretised by ZOH instead of Tustin (unstable).")
    return {
        "$schema": "../schema.json",
        "name": name,
        "description": desc,
        "actuator": ACT,
        "chain": copy.deepcopy(CH4_CHAIN),
        "controller": {"type": "feedback", "sample_rate": "50kHz", "tf": tf},
        "reference": CH4_STEP,
        "simulation": {"t_end": "40ms", "output_dt": "20us", "integrator": "exact"},
        "analysis": {"domain": "discrete", "discretize": method, "chain_dynamics": False, "step_duration": window},
    }


def write(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=2, ensure_ascii=False)
        f.write("\n")


def main():
    d = os.path.join(OUT, "dissertation")
    os.makedirs(d, exist_ok=True)
    for load in ("415g", "230g", "3g"):
        write(os.path.join(d, f"table4.1-{load}.json"), table41(load))
    for kind in TABLE43:
        write(os.path.join(d, f"table4.3-{kind}.json"), table43(kind))
    write(os.path.join(d, "figA.3-zoh.json"), table43("none", "zoh"))
    for case in "123":
        for kind in ("open", "lag", "notch"):
            write(os.path.join(d, f"ch5-case{case}-{kind}.json"), ch5(case, kind))
    for kind in ("open", "pi", "lag", "notch"):
        write(os.path.join(d, f"ch6-tail140us-{kind}.json"), ch6(kind))
    default = ch5("2", "notch")
    default["$schema"] = "schema.json"
    default["name"] = "default"
    default["description"] = ("Default scenario: 415 g PPA40L, PI + notch (Fig. 4.7), t_tail 150 us "
                              "(= dissertation ch. 5.3 case 2).")
    write(os.path.join(OUT, "default.json"), default)


if __name__ == "__main__":
    main()
