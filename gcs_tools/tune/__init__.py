"""Seed-004 tuning procedure (section 3.3, steps 1-5) as a library on flight-log arrays.

    sysid       Step 1 (Appendix A): mixer input -> body rate transfer functions
                (Table 7 forms) by equation error + output error, with MSE.
    dragfit     Step 4 (Appendix B): C_thr, C_lon, C_lat, C_down by curve
                fitting Eq. 2-4, with RMSE and residuals (Table 8, Figs. 20-21).
    complex_rf  Box's complex method with randomisation and forgetting
                (seed 002, Appendix E), the gain optimiser.
    design      Steps 2-3 and 5: roll/pitch PID (Eq. 27) and yaw FF-PI
                (Eq. 28) by ISE optimisation (seed 002, robust over +/-10 %
                models), observer gains (Eq. 30), FL PI (Eq. 20-22), position
                PD (Eq. 34), margins and step metrics with python-control.
    paramfile   the results as FCC parameters (names, units, bounds checked)
                and the files the FCC / ``gcs params load`` read.
    report      PNGs of the fits and the designed loops (matplotlib, Agg).
    pipeline    all of it on an FCC flight log (fcc_log.npz): the DO_SYSID
                windows, the airborne drag data, the design, the outputs --
                what ``gcs tune LOG`` runs (``tune_from_log``, ``write_outputs``).
    fixedwing   the fixed-wing path of ``gcs tune`` (issue #15, seed 002 ch. 6-7):
                elevator -> pitch and aileron -> roll from the DO_SYSID spans of a
                flying-wing log (frequency responses, CIFER-cost transfer-function
                fits, a closed-loop replay), seed 002's PID gains FWP_PIT_* /
                FWP_ROL_* by Complex-RF, nominal and robust; also the angle-loop
                design sitl/experiments/flying_wing_gains.py runs on the model.

The modules above ``pipeline`` take numpy arrays. By hand, a whole run::

    from gcs_tools.tune import design, dragfit, paramfile, report, sysid

    pitch = sysid.fit_pitch_roll(t, delta_ele, q)                 # 250 Hz log, rad/s
    yaw = sysid.fit_yaw(t, delta_rud, r, delay=None)
    drag = dragfit.fit_drag(t, acc_ned, vel_ned, roll, pitch_angle, yaw_angle, u_thr)
    pid = design.design_attitude_pid(pitch, kw=K_w_pitch, robust=True)
    ffpi = design.design_yaw_ffpi(yaw, kw=K_w_yaw, robust=True)
    params = paramfile.fcc_params(pitch=pid, yaw=ffpi, drag=drag, obs_bw_h=20, obs_bw_v=20,
                                  fl_h=design.fl_pi_gains(3.0), fl_v=design.fl_pi_gains(4.0),
                                  pos_h=(0.7, 0.9), pos_v=(1.0, 0.9))
    paramfile.write_param_file("tuned.params", params)             # gcs params load tuned.params
    report.plot_tf_fit(pitch, "pitch.png"); report.plot_drag_fit(drag, "drag.png")
    report.plot_designs({"pitch": pid, "yaw rate": ffpi}, "loops.png")

A fixed-wing log (``fixedwing.is_fixed_wing``) goes through ``fixedwing.tune_from_log`` and
``fixedwing.write_outputs`` instead; ``gcs tune`` chooses.

In SITL, ``sitl tune LOG --truth VEHICLE`` adds the identified-vs-true table
(sitl/tune_truth.py: the simulator's vehicle file in the same terms).
"""
