/* {{ m.generated_by }}
 * {{ m.regenerate }} */

/*
 * Real-time modal damping controller of design {{ m.name }}: modal controllers on the
 * delayed modal estimates, the drive matrix, and the estimator filter banks, every bank a
 * cascade of second-order sections in the RCG biquad form (modalgen's docs/conventions.md;
 * how the pieces are wired and the order of operations: docs/wiring.md).
 *
 * Per sample: {{ m.name }}_step(s, y, u) reads the sensors y and writes the actuator
 * drives u; u depends on y only up to the previous sample (the estimator's one-sample
 * delay). y is read completely before u is written, so both may be the same array. The
 * state lives in the caller's {{ m.name }}_state and the coefficients are constants, so
 * several controllers can run independently.
 *
 * An observer-based controller may be unstable on its own (loop open) even when the
 * closed loop is stable (docs/wiring.md, "The controller on its own"); the reset is
 * {{ m.name }}_init.
{%- for line in m.open_loop %}
 * {{ line }}
{%- endfor %}
 *
 * The outputs are bit-identical to modalgen's reference model (simulate::RtController) if
 * doubles are IEEE 754 binary64 evaluated in double (FLT_EVAL_METHOD 0, e.g. SSE2 or
 * AArch64; not x87) and nothing is contracted into fused multiply-adds: compile with
 * -ffp-contract=off (GCC's default with -std=c99, not with -std=gnu99).
 */
#ifndef {{ guard }}
#define {{ guard }}

{% if m.fixed.is_some() %}#include <stdint.h>

{% endif %}#ifdef __cplusplus
extern "C" {
#endif

#define {{ upper }}_GENERATOR_VERSION "{{ m.version }}"
#define {{ upper }}_DESIGN_SHA256 "{{ m.sha256 }}"

/* Sample rate the coefficients were designed for (Hz). */
#define {{ upper }}_SAMPLE_RATE_HZ {{ m.sample_rate_hz }}

#define {{ upper }}_N_SENSORS {{ m.sensors.len() }}
#define {{ upper }}_N_ACTUATORS {{ m.actuators.len() }}
#define {{ upper }}_N_MODES {{ m.mode_count }}
#define {{ upper }}_N_BANKS {{ m.bank_count }}
#define {{ upper }}_N_SECTIONS {{ m.section_count }}

/* Sensor order (y): index by name, and name by index. */
{% for c in m.sensors %}#define {{ upper }}_SENSOR_{{ c.upper }} {{ c.index }}
{% endfor %}{% for c in m.sensors %}#define {{ upper }}_SENSOR_{{ c.index }} "{{ c.name }}"
{% endfor %}#define {{ upper }}_SENSORS { {% for c in m.sensors %}"{{ c.name }}"{% if !loop.last %}, {% endif %}{% endfor %} }

/* Actuator order (u): index by name, and name by index. */
{% for c in m.actuators %}#define {{ upper }}_ACTUATOR_{{ c.upper }} {{ c.index }}
{% endfor %}{% for c in m.actuators %}#define {{ upper }}_ACTUATOR_{{ c.index }} "{{ c.name }}"
{% endfor %}#define {{ upper }}_ACTUATORS { {% for c in m.actuators %}"{{ c.name }}"{% if !loop.last %}, {% endif %}{% endfor %} }

/* The controller's state; initialise with {{ m.name }}_init before the first step. */
typedef struct {
    /* [w, u] of every second-order section, bank after bank. */
    double section[{{ upper }}_N_SECTIONS][2];
    /* The delayed modal estimates: eta[i] is mode i+1's estimate for this sample. */
    double eta[{{ upper }}_N_MODES];
} {{ m.name }}_state;

{% if let Some(fx) = m.fixed %}/* Fixed-point controller ({{ fx.coefficient_bits }}-bit coefficients, see {{ m.name }}.c): sensors and
 * drives are int32_t counts, value = count * 2^E with these exponents E (design units);
 * sensors are clamped to their full scale in counts ({{ upper }}_FIXED_SENSOR_LIMITS), drives
 * saturate at theirs. Modal estimates and forces use the exponents listed after them. */
#define {{ upper }}_FIXED_COEFFICIENT_BITS {{ fx.coefficient_bits }}
#define {{ upper }}_FIXED_SENSOR_EXPONENTS { {{ fx.sensor_exp }} }
#define {{ upper }}_FIXED_SENSOR_LIMITS { {{ fx.sensor_limit }} }
#define {{ upper }}_FIXED_ACTUATOR_EXPONENTS { {{ fx.actuator_exp }} }
#define {{ upper }}_FIXED_ACTUATOR_LIMITS { {{ fx.actuator_limit }} }
#define {{ upper }}_FIXED_ETA_EXPONENTS { {{ fx.eta_exp }} }
#define {{ upper }}_FIXED_FORCE_EXPONENTS { {{ fx.force_exp }} }

/* The fixed-point controller's state; initialise with {{ m.name }}_init_fixed. */
typedef struct {
    /* [w, u] of every second-order section (int64, per-section exponent). */
    int64_t section[{{ upper }}_N_SECTIONS][2];
    /* The delayed modal estimates (counts). */
    int32_t eta[{{ upper }}_N_MODES];
    /* Saturated stores since the last init (non-zero: the output was clipped somewhere). */
    uint64_t saturations;
} {{ m.name }}_fixed_state;

/* Zero all fixed-point state and the saturation counter. */
void {{ m.name }}_init_fixed({{ m.name }}_fixed_state *s);

/* One fixed-point sample: sensor counts y -> drive counts u (integer only). */
void {{ m.name }}_step_fixed({{ m.name }}_fixed_state *s, const int32_t y[{{ upper }}_N_SENSORS], int32_t u[{{ upper }}_N_ACTUATORS]);

{% endif %}/* Zero all state (also resets a running controller). */
void {{ m.name }}_init({{ m.name }}_state *s);

/* One sample: sensors y (sensor order above) -> actuator drives u (actuator order). */
void {{ m.name }}_step({{ m.name }}_state *s, const double y[{{ upper }}_N_SENSORS], double u[{{ upper }}_N_ACTUATORS]);

#ifdef __cplusplus
}
#endif

#endif /* {{ guard }} */
