"""The estimators' laws, written once in the law subset (:mod:`ballbot.law.subset`).

``complementary`` and ``ekf`` are the entry modules (``step``; both reset with
``odometry.estimator_reset``); ``attitude``, ``odometry`` and ``kinematics`` hold the law
functions they share.
"""
