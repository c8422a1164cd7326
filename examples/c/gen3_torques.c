/* gen3_torques.c - link the generated Gen3 solvers into your own program.
 *
 * Built by the top-level CMakeLists.txt through exsce_generate(); prints the joint torques
 * that hold the embedded Kinova Gen3 still at a given configuration (gravity compensation)
 * and the inverse dynamics of a moving state.
 */
#include <stdio.h>

#include "gen3_solvers.h"

int main(void)
{
    const double q[GEN3_DOF] = {0.1, -0.3, 0.5, 1.2, -0.7, 0.9, 0.4};
    const double qd[GEN3_DOF] = {0.5, -0.4, 0.3, -0.2, 0.6, -0.1, 0.2};
    const double qdd[GEN3_DOF] = {0.3, 0.2, -0.1, 0.4, -0.5, 0.6, -0.2};
    double tau[GEN3_DOF];
    int j;

    gen3_gravity(q, tau);
    printf("gravity:");
    for (j = 0; j < GEN3_DOF; ++j) printf(" %.9g", tau[j]);
    gen3_rne(q, qd, qdd, tau);
    printf("\nrne:    ");
    for (j = 0; j < GEN3_DOF; ++j) printf(" %.9g", tau[j]);
    printf("\n");
    return 0;
}
