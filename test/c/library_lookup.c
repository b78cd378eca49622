/* Looks a jump up in a library header written by `srb-jump library` and prints it as JSON.
 *
 *   library_lookup HEIGHT FORWARD YAW        nearest entry (<prefix>_nearest)
 *   library_lookup HEIGHT FORWARD YAW TOL    exact match within TOL (<prefix>_find), -1 if none
 *
 * Build: cc -std=c99 -Wall -Wextra -Werror -pedantic -I LIBRARY_DIR library_lookup.c
 * Numbers are printed with 17 significant digits, so they round-trip to the plan JSON's. */

#include <stdio.h>
#include <stdlib.h>

#include "srb_jump_library.h"

static void print_vec(const char *name, const double *v, int n, const char *end)
{
  int i;
  printf("\"%s\": [", name);
  for (i = 0; i < n; ++i) {
    printf("%s%.17g", i ? ", " : "", v[i]);
  }
  printf("]%s", end);
}

int main(int argc, char **argv)
{
  double height, forward, yaw, apex_z, normal_impulse;
  int e, k, c, stance_knots;

  if (argc != 4 && argc != 5) {
    fprintf(stderr, "usage: %s HEIGHT FORWARD YAW [TOL]\n", argv[0]);
    return 2;
  }
  height = strtod(argv[1], NULL);
  forward = strtod(argv[2], NULL);
  yaw = strtod(argv[3], NULL);
  e = argc == 5 ? srb_jump_library_find(height, forward, yaw, strtod(argv[4], NULL))
                : srb_jump_library_nearest(height, forward, yaw);
  if (e < 0) {
    printf("{\"entry\": -1, \"n_entries\": %d}\n", SRB_JUMP_LIBRARY_N_ENTRIES);
    return 1;
  }
  /* Figures a controller would read: the apex, the push's normal impulse, stance knots. */
  apex_z = srb_jump_library_position[e][0][2];
  for (k = 0; k <= SRB_JUMP_LIBRARY_N_KNOTS; ++k) {
    if (srb_jump_library_position[e][k][2] > apex_z) {
      apex_z = srb_jump_library_position[e][k][2];
    }
  }
  normal_impulse = 0.0;
  stance_knots = 0;
  for (k = 0; k < SRB_JUMP_LIBRARY_N_KNOTS; ++k) {
    if (srb_jump_library_phase_index[e][k] == SRB_JUMP_LIBRARY_PHASE_PUSH) {
      for (c = 0; c < SRB_JUMP_LIBRARY_N_CONTACTS; ++c) {
        normal_impulse += srb_jump_library_forces[e][k][c][2] *
                          (srb_jump_library_t[e][k + 1] - srb_jump_library_t[e][k]);
      }
    }
    for (c = 0; c < SRB_JUMP_LIBRARY_N_CONTACTS; ++c) {
      stance_knots += srb_jump_library_in_contact[e][k][c];
    }
  }
  printf("{\"entry\": %d, \"n_entries\": %d, \"n_knots\": %d, \"n_contacts\": %d, ", e,
         SRB_JUMP_LIBRARY_N_ENTRIES, SRB_JUMP_LIBRARY_N_KNOTS, SRB_JUMP_LIBRARY_N_CONTACTS);
  printf("\"plan_id\": \"%s\", ", srb_jump_library_plan_id[e]);
  print_vec("key", srb_jump_library_key[e], 3, ", ");
  printf("\"stand_height\": %.17g, \"duration\": %.17g, ", srb_jump_library_stand_height[e],
         srb_jump_library_duration[e]);
  print_vec("final_position", srb_jump_library_position[e][SRB_JUMP_LIBRARY_N_KNOTS], 3, ", ");
  print_vec("final_euler", srb_jump_library_euler[e][SRB_JUMP_LIBRARY_N_KNOTS], 3, ", ");
  print_vec("first_force", srb_jump_library_forces[e][0][0], 3, ", ");
  print_vec("phase_dt", srb_jump_library_phase_dt[e], SRB_JUMP_LIBRARY_N_PHASES, ", ");
  /* The joints at the first knot and at the end (none when the robot has no model). */
  printf("\"n_joints\": %d, ", SRB_JUMP_LIBRARY_N_JOINTS);
#if SRB_JUMP_LIBRARY_N_JOINTS > 0
  printf("\"joint_names\": [");
  for (k = 0; k < SRB_JUMP_LIBRARY_N_JOINTS; ++k) {
    printf("%s\"%s\"", k ? ", " : "", srb_jump_library_joint_names[k]);
  }
  printf("], ");
  print_vec("final_joint_position",
            srb_jump_library_joint_position[e][SRB_JUMP_LIBRARY_N_KNOTS],
            SRB_JUMP_LIBRARY_N_JOINTS, ", ");
  print_vec("first_joint_velocity", srb_jump_library_joint_velocity[e][1],
            SRB_JUMP_LIBRARY_N_JOINTS, ", ");
  print_vec("first_joint_effort", srb_jump_library_joint_effort[e][1],
            SRB_JUMP_LIBRARY_N_JOINTS, ", ");
#endif
  printf("\"apex_z\": %.17g, \"push_normal_impulse\": %.17g, \"stance_contact_knots\": %d}\n",
         apex_z, normal_impulse, stance_knots);
  return 0;
}
