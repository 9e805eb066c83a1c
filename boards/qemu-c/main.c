/* firmware-core through its C API on an emulated Cortex-M4F (QEMU mps2-an386).
 *
 * The cascade scenario of boards/qemu-m4f/src/main.rs, in C: the SPEC joint cascade
 * (CascadeConfig::spec_default's design) with LuGre-observer friction compensation at its
 * 20 kHz tick, against an on-target model of the SPEC DC motor (armature + rotor, gear 100,
 * semi-implicit Euler in 10 substeps per tick) carrying `stiff` LuGre joint friction, with a
 * 16384 count/rev encoder on the motor shaft read through a wrapping 16-bit counter and
 * firmware-core's encoder PLL. Current mode for 20 ms, then a bumpless switch to position mode
 * and a 1 rad joint move at 4 rad/s, 0.5 s in all. Prints the final state over semihosting in
 * the Rust board's lines (all but its arm-feedforward line: the C API has no arm) and exits 0
 * when the joint settled within 1 mrad with no fault.
 *
 * The plant is the Rust board's, operation for operation in f32 (compile with
 * -ffp-contract=off: a fused multiply-add would round differently), its LuGre step
 * firmware-core's and its exp the libm crate's (fdlibm) expf, so both boards print the same
 * values. Also checks the API's refusals: a negative resistance is refused naming
 * `motor.resistance`, and a storage no init succeeded on ticks to zero duty. */
#include <stdint.h>
#include <string.h>

#include "semihosting.h"
#include "servo.h"

#define TICKS 10000u
#define SWITCH_TICK 400u
#define COUNTS_PER_REV 16384.0f
#define BUS_VOLTAGE 48.0f
#define RAMP_SPEED 4.0f /* joint speed of the move, rad/s */
#define TAU_F 6.28318530717958647692f

/* ---- text without printf ---- */

static char line_buf[96];
static unsigned line_len;

static void put(const char *s) {
    while (*s && line_len + 1 < sizeof line_buf) line_buf[line_len++] = *s++;
}

static void put_int(int64_t v) {
    char digits[20];
    unsigned n = 0;
    uint64_t u = v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
    if (v < 0) put("-");
    do {
        digits[n++] = (char)('0' + (int)(u % 10u));
        u /= 10u;
    } while (u != 0 && n < sizeof digits);
    while (n > 0 && line_len + 1 < sizeof line_buf) line_buf[line_len++] = digits[--n];
}

static void emit(void) {
    put("\n");
    line_buf[line_len] = 0;
    semihosting_write0(line_buf);
    line_len = 0;
}

/* ---- the plant: firmware-core's LuGre (Scheme::Zoh) and the board's motor, in f32 ---- */

static float f32_from_bits(uint32_t b) {
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

static uint32_t f32_to_bits(float f) {
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}

static float absf(float x) { return f32_from_bits(f32_to_bits(x) & 0x7fffffffu); }

/* libm (the Rust crate) expf: FreeBSD's e_expf.c, for the arguments the plant gives it
 * (-24 <= x <= 0: no overflow, no underflow, so scalbnf is an exact power-of-two product). */
static float expf_libm(float x) {
    const float ln2_hi = 6.9314575195e-01f, ln2_lo = 1.4286067653e-06f;
    const float inv_ln2 = 1.4426950216e+00f;
    const float p1 = 1.6666625440e-1f, p2 = -2.7667332906e-3f;
    uint32_t hx = f32_to_bits(x);
    int32_t sign = (int32_t)(hx >> 31);
    hx &= 0x7fffffffu;
    if (hx >= 0x42aeac50u) {
        if (hx > 0x7f800000u) return x;                  /* NaN */
        if (hx >= 0x42b17218u && !sign) return x * f32_from_bits(0x7f000000u);
        if (sign && hx >= 0x42cff1b5u) return 0.0f;
    }
    int32_t k;
    float hi, lo;
    if (hx > 0x3eb17218u) {
        if (hx > 0x3f851592u) {
            k = (int32_t)(inv_ln2 * x + (sign ? -0.5f : 0.5f));
        } else {
            k = 1 - sign - sign;
        }
        float kf = (float)k;
        hi = x - kf * ln2_hi;
        lo = kf * ln2_lo;
        x = hi - lo;
    } else if (hx > 0x39000000u) {
        k = 0;
        hi = x;
        lo = 0.0f;
    } else {
        return 1.0f + x;
    }
    float xx = x * x;
    float c = x - xx * (p1 + xx * p2);
    float y = 1.0f + (x * c / (2.0f - c) - lo + hi);
    if (k == 0) return y;
    /* scalbnf(y, k) for -126 <= k <= 127: y * 2^k */
    return y * f32_from_bits((uint32_t)(0x7f + k) << 23);
}

/* firmware_core::math::one_minus_exp_neg */
static float one_minus_exp_neg(float x) {
    const float log2_e = 1.44269504088896340736f;
    const float ln2_hi = 0.6931381f, ln2_lo = 9.058001e-6f;
    if (x <= 0.5f) {
        float t = 1.0f - x * (1.0f / 8.0f);
        t = 1.0f - x * (1.0f / 7.0f) * t;
        t = 1.0f - x * (1.0f / 6.0f) * t;
        t = 1.0f - x * (1.0f / 5.0f) * t;
        t = 1.0f - x * (1.0f / 4.0f) * t;
        t = 1.0f - x * (1.0f / 3.0f) * t;
        t = 1.0f - x * (1.0f / 2.0f) * t;
        return x * t;
    }
    if (x > 88.0f) return 1.0f;
    if (x != x) return x;
    int32_t n = (int32_t)(x * log2_e + 0.5f);
    float nf = (float)n;
    float y = (x - nf * ln2_hi) - nf * ln2_lo;
    float p = 1.0f -
              y * (1.0f -
                   y * (0.5f -
                        y * (1.0f / 6.0f -
                             y * (1.0f / 24.0f -
                                  y * (1.0f / 120.0f - y * (1.0f / 720.0f - y * (1.0f / 5040.0f)))))));
    float scale = f32_from_bits((uint32_t)(127 - n) << 23);
    return 1.0f - p * scale;
}

/* firmware_core::friction::lugre::Lugre with Scheme::Zoh, constant damping, alpha = 2 */
typedef struct {
    ServoLugre p;
    float h, z_max, inv_vs, z;
} Lugre;

static float clampf(float x, float lo, float hi) { return x > hi ? hi : (x < lo ? lo : x); }

static float lugre_g_at_ratio(const Lugre *l, float r) {
    float e = r * r; /* alpha == 2 (checked at set-up) */
    if (e > 24.0f) return l->p.coulomb;
    return l->p.coulomb + (l->p.stiction - l->p.coulomb) * expf_libm(-e);
}

static float lugre_step(Lugre *l, float v) {
    if (!(v - v == 0.0f)) v = 0.0f; /* not finite */
    float speed = absf(v);
    float a = l->p.sigma0 * speed / lugre_g_at_ratio(l, speed * l->inv_vs);
    float h = l->h, z = l->z, x = a * h, next;
    if (x < 1e-3f) {
        next = z + h * (v - a * z) * (1.0f - x * (0.5f - x * (1.0f / 6.0f)));
    } else if (x > 24.0f) {
        next = v / a;
    } else {
        next = z + (v / a - z) * one_minus_exp_neg(x);
    }
    z = clampf(next, -l->z_max, l->z_max);
    l->z = z;
    float zdot = v - a * z;
    return l->p.sigma0 * z + l->p.sigma1 * zdot + l->p.sigma2 * v;
}

/* the SPEC motor: L di/dt = u - R i - Ke w, Jm dw/dt = Kt i - bm w - tau_f / N */
typedef struct {
    ServoMotor p;
    Lugre friction;
    float i, w, theta; /* A, rad/s, rad (motor side) */
} Motor;

static void motor_step(Motor *m, float u, float h) {
    const ServoMotor *p = &m->p;
    float dt = h / 10.0f;
    for (int s = 0; s < 10; s++) {
        float tau_f = lugre_step(&m->friction, m->w / p->gear_ratio);
        m->i = m->i + dt * (u - p->resistance * m->i - p->back_emf_constant * m->w) / p->inductance;
        m->w = m->w + dt * (p->torque_constant * m->i - p->viscous_friction * m->w - tau_f / p->gear_ratio) /
                          p->rotor_inertia;
        m->theta = m->theta + dt * m->w;
    }
}

static float floor_board(float x) {
    float t = (float)(int32_t)x;
    return t > x ? t - 1.0f : t;
}

/* the raw value a 16-bit quadrature counter would hold */
static uint32_t encoder_raw(const Motor *m) {
    float counts = floor_board(m->theta * COUNTS_PER_REV / TAU_F);
    return (uint32_t)(int32_t)counts & 0xffffu;
}

/* ---- the drive through the C API ---- */

static ServoCascadeStorage axis;
static ServoEncoderStorage encoder;
static ServoCascadeStorage never_initialised;

static int streq(const char *a, const char *b) {
    while (*a && *a == *b) a++, b++;
    return *a == *b;
}

static int fail(const char *what) {
    put(what);
    emit();
    put("RESULT FAIL");
    emit();
    return 1;
}

/* the API's refusals: a named field, and zero duty from a storage with no cascade */
static int check_refusals(const ServoJointDesign *good) {
    ServoJointDesign bad = *good;
    ServoError err;
    bad.motor.resistance = -0.6f;
    int32_t code = servo_cascade_init(&bad, &never_initialised, &err);
    put("refused=");
    put(err.field);
    put(" status=");
    put_int(code);
    emit();
    if (code != SERVO_STATUS_NON_POSITIVE || err.code != SERVO_STATUS_NON_POSITIVE ||
        !streq(err.field, "motor.resistance"))
        return 1;
    ServoMeasurement m = {.position = 0.0f, .has_velocity = 0, .current = 0.0f, .bus_voltage = 48.0f};
    ServoSetpoint sp = {.current = 1.0f};
    ServoOutput out;
    out.ran = 7;
    out.duty = 1.0f;
    servo_cascade_tick(&never_initialised, &m, &sp, &out);
    if (out.ran != 0 || out.duty != 0.0f || out.bridge != SERVO_BRIDGE_OFF) return 1;
    if (servo_cascade_init(NULL, &axis, &err) != SERVO_STATUS_NULL_POINTER) return 1;
    if (servo_cascade_set_mode(&never_initialised, SERVO_MODE_CURRENT) != SERVO_STATUS_NOT_INITIALISED)
        return 1;
    return 0;
}

int main(void) {
    ServoJointDesign design;
    servo_joint_design_spec_default(&design);
    /* LuGre compensation of the stiff joint set on the bare joint's inertia, observer gain 10 */
    servo_lugre_stiff_joint(design.tuning.joint_inertia, &design.friction.lugre);
    design.friction.model = SERVO_FRICTION_MODEL_LUGRE;
    design.friction.observer_gain = 10.0f;
    const float h = design.tick_period;

    if (check_refusals(&design) != 0) return fail("refusal check failed");

    ServoError err;
    if (servo_cascade_init(&design, &axis, &err) != SERVO_STATUS_OK) {
        put("config rejected: ");
        put(err.field);
        return fail("");
    }
    const ServoEncoderDesign enc = {
        .counts_per_rev = (uint32_t)COUNTS_PER_REV,
        .counter_bits = 16,
        .ratio = design.motor.gear_ratio,
        .bandwidth = 2000.0f,
        .sample_time = h,
    };
    if (servo_encoder_init(&enc, &encoder, &err) != SERVO_STATUS_OK) return fail("encoder config rejected");

    Motor motor = {.p = design.motor, .i = 0.0f, .w = 0.0f, .theta = 0.0f};
    motor.friction.p = design.friction.lugre;
    motor.friction.h = h / 10.0f;
    motor.friction.z_max = design.friction.lugre.stiction / design.friction.lugre.sigma0;
    motor.friction.inv_vs = 1.0f / design.friction.lugre.stribeck_velocity;
    motor.friction.z = 0.0f;
    if (design.friction.lugre.alpha != 2.0f || design.friction.lugre.has_damping_velocity)
        return fail("plant friction: alpha 2 and constant damping only");

    servo_cascade_set_mode(&axis, SERVO_MODE_CURRENT);
    ServoSetpoint sp = {.position = 0.0f, .velocity = 0.0f, .torque = 0.0f, .current = 1.0f, .current_feedforward = 0.0f};
    float peak_current = 0.0f, duty = 0.0f, start = 0.0f;
    ServoOutput last = {0};
    for (uint32_t k = 0; k < TICKS; k++) {
        /* one-tick computation delay: the duty computed from tick k-1 drives tick k */
        motor_step(&motor, duty * BUS_VOLTAGE, h);
        ServoEncoderEstimate est;
        servo_encoder_update(&encoder, encoder_raw(&motor), &est);
        const ServoMeasurement m = {
            .position = est.position,
            .velocity = est.velocity,
            .has_velocity = 1,
            .current = motor.i,
            .bus_voltage = BUS_VOLTAGE,
        };
        if (k == SWITCH_TICK) {
            /* bumpless switch: hold the present position, then move */
            servo_cascade_set_mode(&axis, SERVO_MODE_POSITION);
            start = est.position;
        }
        if (k >= SWITCH_TICK) {
            /* 1 rad ramp at RAMP_SPEED with velocity feedforward, then hold */
            float t = (float)(k - SWITCH_TICK) * h;
            float q = 1.0f, w = 0.0f;
            if (t * RAMP_SPEED < 1.0f) {
                q = t * RAMP_SPEED;
                w = RAMP_SPEED;
            }
            sp = (ServoSetpoint){.position = start + q, .velocity = w};
        }
        ServoOutput cmd;
        servo_cascade_tick(&axis, &m, &sp, &cmd);
        duty = cmd.duty;
        float a = absf(motor.i);
        if (a > peak_current) peak_current = a;
        last = cmd;
    }
    float q = motor.theta / design.motor.gear_ratio;
    float error = sp.position - q;
    put("ticks=");
    put_int(TICKS);
    emit();
    put("q_urad=");
    put_int((int64_t)(q * 1e6f));
    put(" q_ref_urad=");
    put_int((int64_t)(sp.position * 1e6f));
    emit();
    put("error_urad=");
    put_int((int64_t)(error * 1e6f));
    emit();
    put("velocity_mrad_s=");
    put_int((int64_t)(motor.w / design.motor.gear_ratio * 1e3f));
    emit();
    put("peak_current_ma=");
    put_int((int64_t)(peak_current * 1e3f));
    emit();
    put("fault=");
    put(servo_fault_name(last.fault));
    emit();
    put("friction_estimate_unm=");
    put_int((int64_t)(last.friction * 1e6f));
    emit();
    int ok = last.ran == 1 && last.fault == SERVO_FAULT_NONE && last.mode == SERVO_MODE_POSITION &&
             absf(error) < 1e-3f && peak_current <= 21.0f;
    put(ok ? "RESULT PASS" : "RESULT FAIL");
    emit();
    return ok ? 0 : 1;
}
