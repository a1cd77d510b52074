<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
  <ExternalLoads name="leg_loads">
    <objects>
      <ExternalForce name="ground_reaction">
        <applied_to_body>foot</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>grf_v</force_identifier>
        <point_identifier>grf_p</point_identifier>
        <data_source_name>leg_grf.mot</data_source_name>
      </ExternalForce>
    </objects>
    <datafile>leg_grf.mot</datafile>
  </ExternalLoads>
</OpenSimDocument>
