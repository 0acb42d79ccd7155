/* See compliance_model.h. Loops run over the 6 joints; everything is double precision. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "compliance_model.h"
#include "model_data.h"

static void matmul3(const double a[9], const double b[9], double out[9]) {
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    memcpy(out, r, sizeof r);
}

static void matvec3(const double a[9], const double v[3], double out[3]) {
    double r[3];
    for (int i = 0; i < 3; i++) r[i] = a[3 * i] * v[0] + a[3 * i + 1] * v[1] + a[3 * i + 2] * v[2];
    memcpy(out, r, sizeof r);
}

static void cross3(const double a[3], const double b[3], double out[3]) {
    double r[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    memcpy(out, r, sizeof r);
}

/* Rodrigues: rotation about the unit axis u by angle t */
static void axis_angle(const double u[3], double t, double r[9]) {
    double s = sin(t), c = 1.0 - cos(t);
    double k[9] = {0, -u[2], u[1], u[2], 0, -u[0], -u[1], u[0], 0};
    double kk[9];
    matmul3(k, k, kk);
    for (int i = 0; i < 9; i++) r[i] = (i % 4 == 0 ? 1.0 : 0.0) + s * k[i] + c * kk[i];
}

/* joint frames in the base frame: rotations rot[i] (3x3) and origins org[i] */
static void chain(const SmModel *m, const double q[6], double rot[6][9], double org[6][3]) {
    double r_prev[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, o_prev[3] = {0, 0, 0};
    for (int i = 0; i < 6; i++) {
        const double *p = m->placement[i];
        double pr[9] = {p[0], p[1], p[2], p[4], p[5], p[6], p[8], p[9], p[10]};
        double pp[3] = {p[3], p[7], p[11]}, d[3], rq[9], t[9];
        matvec3(r_prev, pp, d);
        for (int k = 0; k < 3; k++) org[i][k] = o_prev[k] + d[k];
        axis_angle(m->axis[i], q[i], rq);
        matmul3(r_prev, pr, t);
        matmul3(t, rq, rot[i]);
        memcpy(r_prev, rot[i], sizeof r_prev);
        memcpy(o_prev, org[i], sizeof o_prev);
    }
}

static void point_of_6(double rot[6][9], double org[6][3], const double p6[3], double out[3]) {
    double d[3];
    matvec3(rot[5], p6, d);
    for (int k = 0; k < 3; k++) out[k] = org[5][k] + d[k];
}

int sm_limit_violation(const SmModel *m, const double q[6]) {
    for (int i = 0; i < 6; i++)
        if (q[i] < m->lower[i] || q[i] > m->upper[i]) return i;
    return -1;
}

int sm_evaluate(const SmModel *m, const double q[6], const double f[3],
                double tau[6], double dq[6], double dx[3], double *norm) {
    for (int i = 0; i < 6; i++) if (!isfinite(q[i])) return -1;
    for (int i = 0; i < 3; i++) if (!isfinite(f[i])) return -1;
    double rot[6][9], org[6][3], com[6][3], axes[6][3], w[6][3], ee[3], tcp[3], w_ee[3];
    chain(m, q, rot, org);
    for (int i = 0; i < 6; i++) {
        double d[3];
        matvec3(rot[i], m->link_com[i], d);
        for (int k = 0; k < 3; k++) com[i][k] = org[i][k] + d[k];
        matvec3(rot[i], m->axis[i], axes[i]);
        for (int k = 0; k < 3; k++) w[i][k] = m->link_mass[i] * m->gravity[k];
    }
    point_of_6(rot, org, m->ee_com_in_6, ee);
    point_of_6(rot, org, m->tcp_in_6, tcp);
    for (int k = 0; k < 3; k++) w_ee[k] = m->ee_mass * m->gravity[k];

    /* Eq. 4: the wrench at joint 6, then carried down joint by joint (Eq. 3 with R = I); Eq. 5 */
    double force[3], moment[3] = {0, 0, 0}, c[3], r[3];
    for (int k = 0; k < 3; k++) force[k] = f[k] + w_ee[k] + w[5][k];
    for (int k = 0; k < 3; k++) r[k] = tcp[k] - org[5][k];
    cross3(r, f, c);
    for (int k = 0; k < 3; k++) moment[k] += c[k];
    for (int k = 0; k < 3; k++) r[k] = ee[k] - org[5][k];
    cross3(r, w_ee, c);
    for (int k = 0; k < 3; k++) moment[k] += c[k];
    for (int k = 0; k < 3; k++) r[k] = com[5][k] - org[5][k];
    cross3(r, w[5], c);
    for (int k = 0; k < 3; k++) moment[k] += c[k];
    tau[5] = axes[5][0] * moment[0] + axes[5][1] * moment[1] + axes[5][2] * moment[2];
    for (int i = 4; i >= 0; i--) {
        for (int k = 0; k < 3; k++) r[k] = org[i + 1][k] - org[i][k];
        cross3(r, force, c);
        for (int k = 0; k < 3; k++) moment[k] += c[k];
        for (int k = 0; k < 3; k++) r[k] = com[i][k] - org[i][k];
        cross3(r, w[i], c);
        for (int k = 0; k < 3; k++) moment[k] += c[k];
        for (int k = 0; k < 3; k++) force[k] += w[i][k];
        tau[i] = axes[i][0] * moment[0] + axes[i][1] * moment[1] + axes[i][2] * moment[2];
    }

    /* Eq. 6 / 8 */
    double qd[6];
    for (int i = 0; i < 6; i++) {
        const double *s = m->coeff[i];
        double t = tau[i] * m->torque_scale;
        if (t < m->s_min[i]) dq[i] = s[2] * t + s[3];
        else if (t > m->s_max[i]) dq[i] = s[0] * t + s[1];
        else dq[i] = ((s[4] * t + s[5]) * t + s[6]) * t + s[7];
        dq[i] *= m->deflection_scale; /* the table's deflection unit -> rad */
        qd[i] = q[i] + dq[i];
    }
    /* Eq. 9-10 */
    double rot_d[6][9], org_d[6][3], tcp_d[3];
    chain(m, qd, rot_d, org_d);
    point_of_6(rot_d, org_d, m->tcp_in_6, tcp_d);
    for (int k = 0; k < 3; k++) dx[k] = tcp_d[k] - tcp[k];
    *norm = sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]);
    return 0;
}

void sm_default_model(SmModel *m) {
    static const SmModel defaults = SM_MODEL_DATA;
    *m = defaults;
}

double *sm_parameter(SmModel *m, unsigned int vr) {
    if (vr >= SM_VR_GRAVITY && vr < SM_VR_GRAVITY + 3) return &m->gravity[vr - SM_VR_GRAVITY];
    if (vr >= SM_VR_COEFF && vr < SM_VR_COEFF + 48) return &m->coeff[(vr - SM_VR_COEFF) / 8][(vr - SM_VR_COEFF) % 8];
    if (vr >= SM_VR_SMIN && vr < SM_VR_SMIN + 6) return &m->s_min[vr - SM_VR_SMIN];
    if (vr >= SM_VR_SMAX && vr < SM_VR_SMAX + 6) return &m->s_max[vr - SM_VR_SMAX];
    if (vr == SM_VR_TORQUE_SCALE) return &m->torque_scale;
    if (vr == SM_VR_DEFLECTION_SCALE) return &m->deflection_scale;
    return NULL;
}

int sm_nonfinite_input(const double q[6], const double f[3]) {
    for (int i = 0; i < 6; i++) if (!isfinite(q[i])) return i;
    for (int i = 0; i < 3; i++) if (!isfinite(f[i])) return 6 + i;
    return -1;
}

void sm_values_reset(SmValues *v) {
    memset(v, 0, sizeof *v);
    sm_default_model(&v->m);
    for (int i = 0; i < SM_N_INPUTS; i++) v->in[i] = sm_input_start[i];
    v->dirty = 1;
}

int sm_values_evaluate(SmValues *v, int *fresh) {
    *fresh = v->dirty;
    if (!v->dirty) return v->status;
    double *q = v->in, *f = v->in + 6, *o = v->out, norm;
    v->dirty = 0;
    if (sm_evaluate(&v->m, q, f, o, o + 6, o + 12, &norm) != 0) {
        for (int i = 0; i < SM_N_OUTPUTS; i++) o[i] = NAN;
        int i = sm_nonfinite_input(q, f);
        snprintf(v->message, sizeof v->message, "input %s = %g is not finite; outputs are NaN", sm_input_names[i], v->in[i]);
        return v->status = SM_ERROR;
    }
    o[15] = norm;
    int j = sm_limit_violation(&v->m, q);
    if (j >= 0) {
        snprintf(v->message, sizeof v->message, "input q%d = %g rad is outside the joint range [%g, %g] rad", j + 1, q[j],
                 v->m.lower[j], v->m.upper[j]);
        return v->status = SM_WARNING;
    }
    return v->status = SM_OK;
}

int sm_values_get(SmValues *v, unsigned int vr, double *value, int *fresh) {
    *fresh = 0;
    if (vr < SM_N_INPUTS) { *value = v->in[vr]; return SM_OK; }
    if (vr < SM_N_INPUTS + SM_N_OUTPUTS) {
        int s = sm_values_evaluate(v, fresh);
        *value = v->out[vr - SM_N_INPUTS];
        return s;
    }
    double *p = sm_parameter(&v->m, vr);
    if (!p) {
        snprintf(v->message, sizeof v->message, "unknown value reference %u", vr);
        *fresh = 1;
        return SM_ERROR;
    }
    *value = *p;
    return SM_OK;
}

int sm_values_set(SmValues *v, unsigned int vr, double value) {
    if (vr < SM_N_INPUTS) {
        v->in[vr] = value;
        v->dirty = 1;
        return SM_OK;
    }
    double *p = vr < SM_N_INPUTS + SM_N_OUTPUTS ? NULL : sm_parameter(&v->m, vr);
    if (!p) {
        snprintf(v->message, sizeof v->message, "value reference %u is %s", vr,
                 vr < SM_N_INPUTS + SM_N_OUTPUTS ? "an output and cannot be set" : "unknown");
        return SM_ERROR;
    }
    if ((vr == SM_VR_TORQUE_SCALE || vr == SM_VR_DEFLECTION_SCALE) && v->fixed_locked) {
        snprintf(v->message, sizeof v->message, "%s is fixed after initialization",
                 vr == SM_VR_TORQUE_SCALE ? "torque_scale" : "deflection_scale");
        return SM_ERROR;
    }
    if (!isfinite(value)) {
        snprintf(v->message, sizeof v->message, "parameter %u = %g is not finite", vr, value);
        return SM_ERROR;
    }
    *p = value;
    v->dirty = 1;
    return SM_OK;
}
