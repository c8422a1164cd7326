/* gravity_check.c - prints gen3_gravity(q) for q given as 7 arguments (test helper). */
#include <stdio.h>
#include <stdlib.h>

void gen3_gravity(const double *q, double *tau);

int main(int argc, char **argv)
{
    double q[7], tau[7];
    int j;
    if (argc != 8) return 2;
    for (j = 0; j < 7; ++j) q[j] = strtod(argv[j + 1], NULL);
    gen3_gravity(q, tau);
    for (j = 0; j < 7; ++j) printf("%.17g\n", tau[j]);
    return 0;
}
