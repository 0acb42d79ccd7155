/* stiffmill compliance model: joint torques, joint deflections and TCP deviation of a 6R robot
 * (Diaz Posada et al. 2017, Eq. 3-10), the same equations and data as stiffmill.core.
 * Per-model data come from the generated model_data.h. */
#ifndef STIFFMILL_COMPLIANCE_MODEL_H
#define STIFFMILL_COMPLIANCE_MODEL_H

#include "model_data.h"

typedef struct {
    /* kinematics: joint placement in its parent (row-major 4x4), joint axis in its own frame */
    double placement[6][16];
    double axis[6][3];
    double tcp_in_6[3];        /* the TCP in joint frame 6 */
    double ee_com_in_6[3];     /* the end-effector's centre of mass in joint frame 6 */
    double link_mass[6];       /* kg */
    double link_com[6][3];     /* m, in the joint frames */
    double ee_mass;            /* kg */
    double lower[6], upper[6]; /* joint limits, rad */
    /* tunable parameters */
    double gravity[3];         /* m/s^2, base frame */
    double coeff[6][8];        /* S_a .. S_h per joint (Eq. 6) */
    double s_min[6], s_max[6]; /* backlash band, in the table's torque unit */
    double torque_scale;       /* N.m -> the table's torque unit */
    double deflection_scale;   /* the table's deflection unit -> rad */
} SmModel;

/* Evaluate the model for joint values q (rad) and the process force f (N, base frame, at the TCP).
 * Outputs: tau (N.m), dq (rad), dx (m, base frame) and its norm (m). Returns 0, or -1 for a non-finite input. */
int sm_evaluate(const SmModel *m, const double q[6], const double f[3],
                double tau[6], double dq[6], double dx[3], double *norm);

/* Index of the first joint outside its limits, or -1. */
int sm_limit_violation(const SmModel *m, const double q[6]);

void sm_default_model(SmModel *m);

/* The tunable or fixed parameter with value reference vr (layout in model_data.h), or NULL. */
double *sm_parameter(SmModel *m, unsigned int vr);

/* Index of the first non-finite input of q (6) and f (3), numbered 0..8, or -1. */
int sm_nonfinite_input(const double q[6], const double f[3]);

/* The variables of one FMU instance by value reference (layout in model_data.h), shared by the FMI 2 and
 * FMI 3 glue. Outputs are computed when read after a change. Results: SM_OK, SM_WARNING or SM_ERROR, with
 * the reason in `message` (the glue logs it when `fresh` says it is new). */
enum { SM_OK = 0, SM_WARNING = 1, SM_ERROR = 2 };

typedef struct {
    SmModel m;
    double in[SM_N_INPUTS];
    double out[SM_N_OUTPUTS];
    int dirty;
    int status;
    int fixed_locked; /* fixed parameters can no longer be set (after initialization) */
    char message[256];
} SmValues;

void sm_values_reset(SmValues *v);
int sm_values_get(SmValues *v, unsigned int vr, double *value, int *fresh);
int sm_values_set(SmValues *v, unsigned int vr, double value);
int sm_values_evaluate(SmValues *v, int *fresh);

#endif
